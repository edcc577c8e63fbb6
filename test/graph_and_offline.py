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
             str(duration_s), "--mode", "lockstep", "--domain", str(domain), "--out", str(graph)],
            capture_output=True, text=True, timeout=RUN_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, f"run_scenario failed:\n{result.stdout}\n{result.stderr}"
    result = subprocess.run(
        ["pdsr_offline", "--scenario", str(scenario), "--duration", str(duration_s), "--bag",
         "--out", str(offline)], capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    return graph, offline
