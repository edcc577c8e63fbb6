"""Helpers of the pdsr_bag tests: executables and the test-side scripts (processes and
domains come from the project's harness, pdsr_common.testing)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from pdsr_common.testing import executable_path

TEST_DIR = Path(__file__).resolve().parent


def executable(name: str) -> str:
    """``ros2 run pdsr_bag NAME`` resolution: package prefix + lib/pdsr_bag/NAME."""
    return str(executable_path("pdsr_bag", name))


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
