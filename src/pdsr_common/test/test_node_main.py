"""run_node: the exit-code policy and the clean-up order, with a stand-in node (no DDS)."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")

from pdsr_common.node_main import (
    EXIT_BAD_PARAMETER,
    EXIT_FAILURE,
    EXIT_OK,
    run_node,
)
from pdsr_common.ros_parameters import ParameterError


class StandInNode:
    """Records what run_node does to it (a real Node would start DDS discovery)."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def destroy_node(self) -> None:
        self.calls.append("destroy")


class RunFailedError(Exception):
    pass


def refuse() -> StandInNode:
    raise ParameterError("parameter 'x' = -1 is outside the allowed range [0, 1]")


def test_a_refused_parameter_is_one_fatal_line_and_exit_code_2(capfd):
    assert run_node(refuse, "some_node", []) == EXIT_BAD_PARAMETER == 2
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "FATAL" in lines[0] and "some_node" in lines[0]
    assert "refusing to start: parameter 'x'" in lines[0]


def test_the_spin_result_is_the_exit_code_and_cleanup_runs_before_destroy():
    node = StandInNode()

    def spin(n: StandInNode) -> int:
        n.calls.append("spin")
        return EXIT_FAILURE

    code = run_node(lambda: node, "some_node", [], spin=spin,
                    cleanup=lambda n: n.calls.append("cleanup"))
    assert code == 1
    assert node.calls == ["spin", "cleanup", "destroy"]


def test_ctrl_c_while_spinning_is_exit_0_with_cleanup():
    node = StandInNode()

    def spin(n: StandInNode) -> None:
        raise KeyboardInterrupt

    code = run_node(lambda: node, "some_node", [], spin=spin,
                    cleanup=lambda n: n.calls.append("cleanup"))
    assert code == EXIT_OK == 0
    assert node.calls == ["cleanup", "destroy"]


def test_a_listed_failure_is_exit_code_1_and_others_propagate(capfd):
    node = StandInNode()

    def spin(n: StandInNode) -> None:
        raise RunFailedError("disk full")

    assert run_node(lambda: node, "some_node", [], spin=spin, failures=(RunFailedError,)) == 1
    assert "error: disk full" in capfd.readouterr().err
    assert node.calls == ["destroy"]

    other = StandInNode()
    with pytest.raises(RunFailedError):
        run_node(lambda: other, "some_node", [], spin=spin)
    assert other.calls == ["destroy"]  # destroyed, and rclpy shut down, even then


def test_rclpy_is_shut_down_after_every_run():
    import rclpy

    run_node(refuse, "some_node", [])
    assert not rclpy.ok()


def test_missing_params_files_are_named(tmp_path):
    from pdsr_common.node_main import missing_params_files

    (tmp_path / "config").mkdir()
    (tmp_path / "config" / "a.yaml").write_text("{}")
    argv = ["node", "--ros-args", "--params-file", "config/a.yaml",
            "--params-file", "config/b.yaml", "--params-file", str(tmp_path / "config/a.yaml")]
    # a.yaml exists relative to tmp_path and absolutely; b.yaml does not.
    assert missing_params_files(argv, cwd=tmp_path) == ["config/b.yaml"]
    # From another folder the relative one is missing too.
    assert missing_params_files(argv, cwd=tmp_path / "config") == ["config/a.yaml",
                                                                  "config/b.yaml"]
    # Outside --ros-args the words are the program's own arguments.
    assert missing_params_files(["node", "--params-file", "nothing.yaml"], cwd=tmp_path) == []


def test_relative_params_file_from_another_folder_is_one_line(tmp_path):
    import subprocess

    from ament_index_python.packages import get_package_prefix

    exe = f"{get_package_prefix('pdsr_control')}/lib/pdsr_control/tsmc_node"
    result = subprocess.run([exe, "--ros-args", "--params-file", "config/tsmc.yaml"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0] == (f"tsmc_node: --params-file config/tsmc.yaml: no such file (a relative "
                        f"path is taken from the current folder, {tmp_path})")
