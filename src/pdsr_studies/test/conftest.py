"""Fixtures of the pdsr_studies tests: the pdsr_bag tests' helpers (pdsr_bag_testing: the
executables, a synthetic run's bag, the old-layout typestore) are importable here too, for the
pdsr_plot tests (pytest --import-mode=importlib)."""

import sys
from pathlib import Path

BAG_TEST_DIR = Path(__file__).resolve().parents[2] / "pdsr_bag" / "test"
if str(BAG_TEST_DIR) not in sys.path:
    sys.path.insert(0, str(BAG_TEST_DIR))
