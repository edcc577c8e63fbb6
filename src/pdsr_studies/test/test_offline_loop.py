"""pdsr_offline's compiled loop against its Python loop (PlantSimulator and the class-based
controller, the nodes' code): the same series, bit for bit, on every scenario it runs; the
configurations it does not run take the Python loop; without numba the Python loop runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_studies.offline import parameter_files, resolve_scenario, run

from pdsr_sim import kernels
from pdsr_studies import offline_loop

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
SCENARIOS = sorted(p.stem for p in (CONFIG_DIR / "scenarios").glob("*.yaml"))
HORIZON_S = 3.0
"""Long enough for the slope to move and the laws to saturate and leave saturation."""
needs_numba = pytest.mark.skipif(not kernels.numba_available(), reason="numba not installed")


def _parameters(scenario: str, **overrides: object) -> dict:
    files = parameter_files(CONFIG_DIR, resolve_scenario(scenario, CONFIG_DIR), [])
    return {**load_parameter_files(files), "horizon": HORIZON_S, **overrides}


def _bits(series: dict[str, list[float]]) -> dict[str, bytes]:
    """Each series as the bytes of its float64 values (-0.0 differs from 0.0, NaN is equal to
    itself)."""
    return {key: np.asarray(values, dtype=np.float64).tobytes() for key, values in series.items()}


def _compiled_runs(parameters: dict) -> bool:
    from pdsr_control.parameters import ControllerConfig
    from pdsr_sim.simulator import PlantConfig

    return offline_loop.unsupported(PlantConfig.from_parameters(parameters),
                                    ControllerConfig.from_parameters(parameters), False) is None


@needs_numba
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_compiled_loop_gives_the_python_loops_series_bit_for_bit(scenario):
    parameters = _parameters(scenario)
    python = run(dict(parameters), loop="python")
    default = run(dict(parameters))
    assert list(default) == list(python)
    assert _bits(default) == _bits(python)
    if _compiled_runs(parameters):
        assert _bits(run(dict(parameters), loop="compiled")) == _bits(python)
    assert len(python["t"]) == round(HORIZON_S * parameters["control_rate_hz"]) + 1


@needs_numba
def test_the_full_horizon_of_the_default_scenario_is_bit_for_bit_too():
    parameters = _parameters("variable_slope", horizon=20.0)
    assert _bits(run(dict(parameters), loop="compiled")) == _bits(run(dict(parameters),
                                                                      loop="python"))


@needs_numba
@pytest.mark.parametrize("overrides", [
    {"profile.type": "step", "profile.step_time": 1.0},
    {"profile.type": "ramp", "profile.ramp_start": 0.5, "profile.ramp_end": 2.0},
    {"output.torque_max": 2.0, "plant.max_command_magnitude": 1.6},
    {"tsmc.k": 400.0, "boundary_layer.width": 0.01},
])
def test_other_profiles_rejected_commands_and_options_are_bit_for_bit(overrides):
    parameters = _parameters("variable_slope", **overrides)
    compiled = run(dict(parameters), loop="compiled")
    python = run(dict(parameters), loop="python")
    assert _bits(compiled) == _bits(python)
    if "plant.max_command_magnitude" in overrides:  # the case exists: commands were rejected
        assert python["rejected_commands"][0] > 0


@needs_numba
@pytest.mark.parametrize(("scenario", "overrides", "reason"), [
    ("variable_slope_noisy", {}, offline_loop.NOT_COMPILED_SENSORS),
    ("variable_slope_wireless", {}, offline_loop.NOT_COMPILED_LINK),
    ("variable_slope_position_hold", {}, offline_loop.NOT_COMPILED_LAW),
    ("variable_slope_implicit", {"delay_compensation.periods": 1},
     offline_loop.NOT_COMPILED_LAW),
])
def test_what_the_compiled_loop_does_not_run_takes_the_python_loop(scenario, overrides, reason):
    parameters = _parameters(scenario, **overrides)
    assert not _compiled_runs(parameters)
    with pytest.raises(ValueError, match="compiled offline loop does not run") as refused:
        run(dict(parameters), loop="compiled")
    assert reason in str(refused.value)
    assert _bits(run(dict(parameters))) == _bits(run(dict(parameters), loop="python"))


def test_a_bag_and_no_numba_take_the_python_loop(monkeypatch):
    from pdsr_control.parameters import ControllerConfig
    from pdsr_sim.simulator import PlantConfig

    parameters = _parameters("variable_slope")
    plant, controller = (PlantConfig.from_parameters(parameters),
                         ControllerConfig.from_parameters(parameters))
    assert offline_loop.unsupported(plant, controller, True) == offline_loop.NOT_COMPILED_BAG
    monkeypatch.setenv("PDSR_NUMBA", "0")
    assert offline_loop.unsupported(plant, controller, False) == offline_loop.NOT_COMPILED_SCALAR
    with pytest.raises(ValueError, match="numba is not available"):
        run(dict(parameters), loop="compiled")
    with pytest.raises(ValueError, match="unknown offline loop 'fast'"):
        run(dict(parameters), loop="fast")


@needs_numba
def test_the_climb_limit_is_refused_with_the_controllers_own_message():
    # the controller's model believes in a pendulum too light to hold the scenario's slope
    parameters = _parameters("variable_slope", **{"model.pendulum_mass": 0.2})
    errors = []
    for loop in ("compiled", "python"):
        with pytest.raises(ValueError, match="climb") as refused:
            run(dict(parameters), loop=loop)
        errors.append(str(refused.value))
    assert errors[0] == errors[1]


@pytest.mark.slow  # a Python process without numba, its plant in pure Python
def test_without_numba_the_python_loop_runs_the_default_scenario(tmp_path):
    """In a process where numba cannot be imported the run takes the Python loop (pure-Python
    plant) and gives what this process's Python loop gives (the plant's python and numba forms
    agree to the bit: test_kernels)."""
    script = tmp_path / "no_numba.py"
    script.write_text(f"""
import sys
sys.modules["numba"] = None  # import numba -> ImportError
sys.path.insert(0, {str(Path(__file__).parent)!r})
import test_offline_loop
from pdsr_studies.offline import run
series = run(test_offline_loop._parameters("variable_slope"))
sys.stdout.buffer.write(b"".join(test_offline_loop._bits(series).values()))
""")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, timeout=600,
                          check=False)
    assert done.returncode == 0, done.stderr.decode()
    expected = run(_parameters("variable_slope"), loop="python")
    assert done.stdout == b"".join(_bits(expected).values())


HEAVY_MODULES = ("rclpy", "rosbags", "mcap", "matplotlib", "pdsr_bag.bag_io")
"""What a run without --bag does not need (docs/performance.md, "Offline runner")."""


@pytest.mark.slow  # a pdsr_offline process
def test_a_run_without_a_bag_imports_no_ros_bag_or_plot_library(tmp_path):
    script = (f"import sys\nfrom pdsr_studies.offline import main\n"
              f"code = main(['--scenario', 'variable_slope', '--duration', '0.5', '--out', "
              f"{str(tmp_path / 'run')!r}, '--config-dir', {str(CONFIG_DIR)!r}])\n"
              f"print(sorted(m for m in {HEAVY_MODULES!r} if m in sys.modules))\n"
              f"sys.exit(code)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[]"
    assert (tmp_path / "run" / "metrics.json").is_file()
