"""Paths of the repository, for the top-level tests (the harness is pdsr_common.testing)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO_ROOT / "config"
