"""One scenario file through the real node graph (lockstep) and through pdsr_offline, each
writing a bag: what the graph == offline tests of the top-level suite compare."""

from __future__ import annotations

import subprocess
from pathlib import Path

from pdsr_common.testing import claim_domain
from repo_paths import REPO_ROOT

RUN_TIMEOUT_S = 240.0


def run_graph_and_offline(scenario: Path, duration_s: float, out: Path) -> tuple[Path, Path]:
    """``(out/graph, out/offline)``: ``scripts/run_scenario.sh`` in lockstep (its own claimed
    domain) and ``pdsr_offline --bag`` of ``scenario`` over ``duration_s`` [s]; each must exit
    0 (else the assertion shows its output)."""
    graph, offline = out / "graph", out / "offline"
    with claim_domain() as domain:
        result = subprocess.run(
            ["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), str(scenario), "--duration",
             str(duration_s), "--mode", "lockstep", "--domain", str(domain), "--out", str(graph),
             "--no-figures"],  # the tests compare bags and metrics
            capture_output=True, text=True, timeout=RUN_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, f"run_scenario failed:\n{result.stdout}\n{result.stderr}"
    run_offline("--scenario", str(scenario), "--duration", str(duration_s), "--bag", "--out",
                str(offline))
    return graph, offline


def run_offline(*args: str) -> None:
    """``pdsr_offline ARGS`` run in this process (its ``main``, the executable's entry point,
    with the same arguments): the reference run of the graph == offline tests without a fresh
    interpreter's start-up and first-run imports each time (about 2 s a call; the executable
    itself is tested in test_cli_errors.py and test_executables.py). Fails unless it exits 0."""
    from pdsr_studies.offline import main

    assert main(list(args)) == 0, args
