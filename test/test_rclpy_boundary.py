"""Exactly one module under src/ touches rclpy's, rcl's or rmw's private names:
pdsr_common/rclpy_compat.py (docs/architecture.md, "The boundary to rclpy's internals").

An AST scan of every non-test module of src/*/ (setup.py and test folders excluded). Private
means: an import of a module path with a component that starts with ``_`` under rclpy/rcl/rmw
(``rclpy._rclpy_pybind11``) or rclpy's ``impl`` package; an attribute or ``getattr`` string
from :data:`PRIVATE_NAMES` (rclpy's private attributes and the methods of its C handles); a
``ctypes`` import in a module that names rcl, rcutils or rmw.
"""

from __future__ import annotations

import ast
from pathlib import Path

from repo_paths import REPO_ROOT as ROOT

BOUNDARY = Path("src/pdsr_common/pdsr_common/rclpy_compat.py")
ROS_PACKAGES = ("rclpy", "rcl", "rmw", "rcutils")
PRIVATE_NAMES = frozenset({
    # private attributes of rclpy's Python objects
    "_parameter_overrides", "_parameters", "_sigint_gc", "_callback_type",
    "_take_subscription", "_rclpy", "__dict__",
    # C handles (``entity.handle``) and their methods
    "handle", "pointer", "take_message", "call_timer", "is_timer_ready",
    "service_take_request", "get_now",
})
ROS_C_WORDS = ("librcl", "librcutils", "librmw", "rcl_", "rcutils_", "rmw_")


def module_problems(source: str) -> list[str]:
    """What in ``source`` touches a private rclpy/rcl/rmw name (empty: nothing)."""
    tree = ast.parse(source)
    problems: list[str] = []
    uses_ctypes = False
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = ([alias.name for alias in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""])
            for name in names:
                parts = name.split(".")
                if parts[0] == "ctypes":
                    uses_ctypes = True
                if parts[0] in ROS_PACKAGES and any(p.startswith("_") or p == "impl"
                                                    for p in parts[1:]):
                    problems.append(f"line {node.lineno}: import {name}")
            if isinstance(node, ast.ImportFrom) and node.module in ROS_PACKAGES:
                problems += [f"line {node.lineno}: import {node.module}.{alias.name}"
                             for alias in node.names if alias.name.startswith("_")]
        elif isinstance(node, ast.Attribute) and node.attr in PRIVATE_NAMES:
            problems.append(f"line {node.lineno}: .{node.attr}")
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id in ("getattr", "setattr", "hasattr") and len(node.args) >= 2
              and isinstance(node.args[1], ast.Constant) and node.args[1].value in PRIVATE_NAMES):
            problems.append(f"line {node.lineno}: {node.func.id}(..., {node.args[1].value!r})")
    if uses_ctypes and any(word in source for word in ROS_C_WORDS):
        problems.append("ctypes on rcl/rcutils/rmw")
    return problems


def source_modules() -> list[Path]:
    """Every non-test .py of src/*/ (relative to the repository)."""
    return sorted(path.relative_to(ROOT) for path in (ROOT / "src").glob("*/**/*.py")
                  if "test" not in path.relative_to(ROOT).parts and path.name != "setup.py")


def test_exactly_one_module_touches_private_rclpy_names() -> None:
    offenders = {str(path): problems for path in source_modules()
                 if (problems := module_problems((ROOT / path).read_text()))}
    assert set(offenders) == {str(BOUNDARY)}, {
        path: problems for path, problems in offenders.items() if path != str(BOUNDARY)}


def test_the_scan_finds_each_kind_of_private_use() -> None:
    samples = {
        "from rclpy._rclpy_pybind11 import RCLError": "import rclpy._rclpy_pybind11",
        "from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy":
            "import rclpy.impl.implementation_singleton",
        "import rclpy._rclpy_pybind11": "import rclpy._rclpy_pybind11",
        "given = node._parameter_overrides": "._parameter_overrides",
        "given = getattr(node, '_parameter_overrides', None)":
            "getattr(..., '_parameter_overrides')",
        "guard = executor._sigint_gc": "._sigint_gc",
        "context.__dict__.pop('x')": ".__dict__",
        "sub.handle.take_message": ".take_message",
        "timer.handle.call_timer()": ".call_timer",
        "import ctypes\nlib = ctypes.CDLL('librcl.so')": "ctypes on rcl/rcutils/rmw",
    }
    for source, expected in samples.items():
        assert any(expected in problem for problem in module_problems(source)), source


def test_the_scan_passes_public_use() -> None:
    clean = ("import rclpy\nfrom rclpy.node import Node\nfrom rclpy.signals import "
             "SignalHandlerOptions\nimport ctypes\nlibc = ctypes.CDLL(None)\n"
             "node.get_parameters_by_prefix('')\nself._private_of_mine = 1\n")
    assert module_problems(clean) == []
