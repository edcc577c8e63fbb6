"""Fixtures of the pdsr_viz tests: the project's harness (pdsr_common.testing) and the
WebSocket client in foxglove_client.py."""

from __future__ import annotations

import sys
from pathlib import Path

TEST_DIR = Path(__file__).resolve().parent
if str(TEST_DIR) not in sys.path:
    sys.path.insert(0, str(TEST_DIR))
