"""Top-level integration tests: make test/ importable (repo_paths, fault_observer)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
