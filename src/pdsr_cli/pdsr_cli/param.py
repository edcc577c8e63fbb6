"""``ros2 param list | get | set | dump`` over the nodes' rcl_interfaces parameter services."""

from __future__ import annotations

import argparse
import difflib
import sys

import yaml
from rcl_interfaces.msg import Parameter, ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import get_parameter_value, parameter_value_to_python

from pdsr_cli.graph import CliError, absolute_name, cli_node, node_names, wait_for_discovery

SERVICE_TIMEOUT_S = 5.0
UNDECLARED_REASON = "Invalid access to undeclared parameter(s)"
"""How rclpy's parameter service starts its reason for a name the node did not declare (in
Jazzy followed by an empty list: its generator is consumed before the message is built)."""
"""Longest wait for a parameter service and its answer [s]."""

VALUE_LABELS = {
    ParameterType.PARAMETER_BOOL: "Boolean value is:",
    ParameterType.PARAMETER_INTEGER: "Integer value is:",
    ParameterType.PARAMETER_DOUBLE: "Double value is:",
    ParameterType.PARAMETER_STRING: "String value is:",
    ParameterType.PARAMETER_BYTE_ARRAY: "Byte values are:",
    ParameterType.PARAMETER_BOOL_ARRAY: "Boolean values are:",
    ParameterType.PARAMETER_INTEGER_ARRAY: "Integer values are:",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "Double values are:",
    ParameterType.PARAMETER_STRING_ARRAY: "String values are:",
}
TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: "boolean",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte array",
    ParameterType.PARAMETER_BOOL_ARRAY: "boolean array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double array",
    ParameterType.PARAMETER_STRING_ARRAY: "string array",
    ParameterType.PARAMETER_NOT_SET: "not set",
}


def add_verbs(subparsers, add_common) -> None:
    parser = subparsers.add_parser("list", help="Output a list of available parameters")
    add_common(parser)
    parser.add_argument("node_name", nargs="?", help="Name of the ROS node")
    parser.add_argument("--param-type", action="store_true",
                        help="Print parameter types with parameter names")
    parser.set_defaults(func=list_parameters)

    parser = subparsers.add_parser("get", help="Get parameter")
    add_common(parser)
    parser.add_argument("node_name", help="Name of the ROS node")
    parser.add_argument("parameter_name", help="Name of the parameter")
    parser.add_argument("--hide-type", action="store_true", help="Hide the type information")
    parser.set_defaults(func=get)

    parser = subparsers.add_parser("set", help="Set parameter")
    add_common(parser)
    parser.add_argument("node_name", help="Name of the ROS node")
    parser.add_argument("parameter_name", help="Name of the parameter")
    parser.add_argument("value", help="Value of the parameter (YAML: 1, 1.0, true, text, [1, 2])")
    parser.set_defaults(func=set_parameter)

    parser = subparsers.add_parser("dump", help="Show all of the parameters of a node in a YAML "
                                   "file format")
    add_common(parser)
    parser.add_argument("node_name", help="Name of the ROS node")
    parser.set_defaults(func=dump)


class _Client:
    """Calls of one node's parameter services from the CLI's node."""

    def __init__(self, node, executor, target: str) -> None:
        self.node, self.executor, self.target = node, executor, target

    def call(self, srv_type, service: str, request):
        name = f"{self.target}/{service}"
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT_S):
                raise CliError(f"Wait for service timed out waiting for parameter services for "
                               f"node {self.target}")
            future = client.call_async(request)
            self.executor.spin_until_future_complete(future, timeout_sec=SERVICE_TIMEOUT_S)
            if not future.done():
                raise CliError(f"no answer from {name} within {SERVICE_TIMEOUT_S:g} s")
            if future.exception() is not None:
                raise CliError(f"Exception while calling service of node '{self.target}': "
                               f"{future.exception()}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def names(self) -> list[str]:
        return sorted(self.call(ListParameters, "list_parameters",
                                ListParameters.Request()).result.names)

    def values(self, names: list[str]):
        return self.call(GetParameters, "get_parameters", GetParameters.Request(names=names)).values

    def types(self, names: list[str]) -> dict[str, int]:
        response = self.call(DescribeParameters, "describe_parameters",
                             DescribeParameters.Request(names=names))
        return {d.name: d.type for d in response.descriptors}


def _target(node, executor, name: str, spin_time: float) -> _Client:
    target = absolute_name(name)
    wait_for_discovery(node, executor, spin_time,
                       until=lambda: target in node_names(node, include_hidden=True))
    if target not in node_names(node, include_hidden=True):
        raise CliError("Node not found")
    return _Client(node, executor, target)


def list_parameters(args: argparse.Namespace) -> int:
    with cli_node() as (node, executor):
        if args.node_name:
            targets = [_target(node, executor, args.node_name, args.spin_time)]
        else:
            wait_for_discovery(node, executor, args.spin_time)
            targets = [_Client(node, executor, name) for name in node_names(node)]
        for client in targets:
            try:
                names = client.names()
            except CliError as error:
                print(error, file=sys.stderr)
                continue
            if not args.node_name:
                print(f"{client.target}:")
            types = client.types(names) if args.param_type else {}
            for name in names:
                if args.param_type:
                    print(f"  {name} (type: {TYPE_NAMES.get(types.get(name), 'unknown')})")
                else:
                    print(f"  {name}")
    return 0


def get(args: argparse.Namespace) -> int:
    with cli_node() as (node, executor):
        client = _target(node, executor, args.node_name, args.spin_time)
        values = client.values([args.parameter_name])
    if not values:
        raise CliError("Parameter not set")
    value = values[0]
    if value.type == ParameterType.PARAMETER_NOT_SET:
        print("Parameter not set.")
        return 0
    python = parameter_value_to_python(value)
    if hasattr(python, "tolist"):
        python = python.tolist()
    if isinstance(python, tuple):
        python = list(python)
    print(python if args.hide_type else f"{VALUE_LABELS[value.type]} {python}")
    return 0


def set_parameter(args: argparse.Namespace) -> int:
    parameter = Parameter(name=args.parameter_name, value=get_parameter_value(args.value))
    with cli_node() as (node, executor):
        client = _target(node, executor, args.node_name, args.spin_time)
        response = client.call(SetParameters, "set_parameters",
                               SetParameters.Request(parameters=[parameter]))
        result = response.results[0]
        reason = result.reason
        if not result.successful and reason.startswith(UNDECLARED_REASON):
            reason = undeclared_reason(args.parameter_name, client.target, client.names())
    if result.successful:
        print("Set parameter successful" + (f": {result.reason}" if result.reason else ""))
        return 0
    print("Setting parameter failed" + (f": {reason}" if reason else ""), file=sys.stderr)
    return 1


def undeclared_reason(name: str, node: str, declared: list[str]) -> str:
    """The reason for a set of ``name`` that ``node`` does not declare: names it, and the
    closest declared name."""
    close = difflib.get_close_matches(name, declared, n=1, cutoff=0.6)
    hint = f" (closest declared: '{close[0]}')" if close else ""
    return f"parameter '{name}' is not declared by {node}{hint}"


def _insert(tree: dict, dotted: str, value) -> None:
    """``a.b.c = v`` -> ``{a: {b: {c: v}}}`` (ros2 param dump's nesting)."""
    *parents, leaf = dotted.split(".")
    for part in parents:
        tree = tree.setdefault(part, {})
    tree[leaf] = value


def dump(args: argparse.Namespace) -> int:
    with cli_node() as (node, executor):
        client = _target(node, executor, args.node_name, args.spin_time)
        names = client.names()
        values = client.values(names) if names else []
    parameters: dict = {}
    for name, value in zip(names, values, strict=True):
        python = parameter_value_to_python(value)
        if hasattr(python, "tolist"):
            python = python.tolist()
        if isinstance(python, tuple):
            python = list(python)
        _insert(parameters, name, python)
    print(yaml.safe_dump({client.target: {"ros__parameters": parameters}},
                         default_flow_style=False))
    return 0
