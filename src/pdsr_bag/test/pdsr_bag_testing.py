"""Helpers of the pdsr_bag tests (and of pdsr_plot's in pdsr_studies): executables, a synthetic
run's bag and the test-side scripts (processes and domains come from the project's harness,
pdsr_common.testing)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np
from pdsr_bag.bag_io import BagWriter, make_qos, make_typestore
from pdsr_common.testing import executable_path

TEST_DIR = Path(__file__).resolve().parent


TOOL_PACKAGES = {"pdsr_plot": "pdsr_studies"}
"""The bag tools that another package installs (default: pdsr_bag)."""
TS = 0.001
"""Sample period of the synthetic run [s]."""
N = 3000
"""Samples of the synthetic run."""


def executable(name: str) -> str:
    """``ros2 run PKG NAME`` resolution: package prefix + lib/PKG/NAME (PKG: pdsr_bag, or the
    package of :data:`TOOL_PACKAGES`)."""
    package = TOOL_PACKAGES.get(name, "pdsr_bag")
    return str(executable_path(package, name))


def tool_env() -> dict[str, str]:
    """The environment of a command-line tool that joins no DDS graph (pdsr_plot, the
    player's argument errors)."""
    return dict(os.environ, PYTHONUNBUFFERED="1")


PLANT_STATE = "pdsr_msgs/msg/PlantState"
NEW_PLANT_STATE_FIELD = "int64 applied_state_seq"
"""The first line that today's PlantState.msg has and the layout before issue 20 had not."""


def old_layout_typestore():
    """A Jazzy typestore with the project's messages, ``PlantState`` in its layout before
    ``applied_state_seq`` (today's ``.msg`` cut at that field): a bag written with it is a bag
    recorded before the field existed (schema, type hash and bytes)."""
    from pdsr_bag.bag_io import PROJECT_MSG_PACKAGES, ensure_type, find_msg_text
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    text = find_msg_text(PLANT_STATE)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    typestore.register(get_types_from_msg(text[:text.index(NEW_PLANT_STATE_FIELD)],
                                          PLANT_STATE))
    assert PROJECT_MSG_PACKAGES == ("pdsr_msgs",)
    for name in ("TorqueCommand", "ControllerState", "SlopeState"):
        assert ensure_type(typestore, f"pdsr_msgs/msg/{name}")
    assert "applied_state_seq" not in dict(typestore.fielddefs[PLANT_STATE][1])
    return typestore


def publisher_command(*args: str) -> list[str]:
    return [sys.executable, str(TEST_DIR / "stream_publisher.py"), *args]


def unsaturated(t: float) -> float:
    return 2.0 * np.sin(2 * np.pi * t)


def make(cls, **values):
    """``cls(**values)`` with every other field 0 of its type (messages may gain fields)."""
    import dataclasses

    for item in dataclasses.fields(cls):
        values.setdefault(item.name, 0 if "int" in str(item.type) else 0.0)
    return cls(**values)


def write_run(path, parameters: dict | None = None, skip_command_of: int = -1,
              applied=lambda n: n - 1, old_layout: bool = False) -> None:
    """A synthetic run; ``applied(n)``: PlantState.applied_state_seq of sample n;
    ``old_layout``: PlantState as recorded before that field existed."""
    ts = old_layout_typestore() if old_layout else make_typestore()
    T = ts.types
    with BagWriter(path, ts) as writer:
        plant = writer.add_topic("/plant_state", "pdsr_msgs/msg/PlantState", [make_qos()])
        command = writer.add_topic("/torque_command", "pdsr_msgs/msg/TorqueCommand", [make_qos()])
        control = writer.add_topic("/controller_state", "pdsr_msgs/msg/ControllerState",
                                   [make_qos()])
        if parameters is not None:
            writer.set_custom_data("pdsr_bag.parameters", json.dumps(parameters))
        for n in range(N):
            t = n * TS
            ns = n * 1_000_000
            header = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                frame_id="")
            theta = 0.2 + 0.1 * np.exp(-t / 0.2)
            writer.write(plant, ns, bytes(ts.serialize_cdr(T["pdsr_msgs/msg/PlantState"](
                header=header, seq=n, theta=theta, theta_dot=0.5 * t, alpha=0.0, alpha_dot=0.0,
                alpha_ddot=0.0, phi=0.0, phi_dot=0.0, x=3.0 + 0.5 * t, applied_torque=0.05,
                **({} if old_layout else {"applied_state_seq": applied(n)})),
                "pdsr_msgs/msg/PlantState")))
            u = unsaturated(t)
            if n != skip_command_of:
                writer.write(command, ns + 1, bytes(ts.serialize_cdr(
                    T["pdsr_msgs/msg/TorqueCommand"](header=header, state_seq=n,
                                                     torque=float(np.clip(u, -1.0, 1.5)),
                                                     torque_unsaturated=u),
                    "pdsr_msgs/msg/TorqueCommand")))
            writer.write(control, ns + 2, bytes(ts.serialize_cdr(
                make(
                    T["pdsr_msgs/msg/ControllerState"],
                    header=header, state_seq=n, controller="tsmc", reference=0.2, equilibrium=0.2,
                    reference_dot=0.0, reference_ddot=0.0, error=theta - 0.2, error_dot=0.0,
                    s1=0.0, s2=0.0, observer_z=0.0, observer_s=0.0, disturbance_estimate=0.3,
                    drift=0.1, input_gain=2.0, virtual_control=0.0,
                    observer_reset=n == 0),
                "pdsr_msgs/msg/ControllerState")))
