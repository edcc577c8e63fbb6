"""Top-level integration tests: make test/ importable (ros_processes helpers)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
