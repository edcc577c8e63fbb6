"""Make the package sources importable (pytest --import-mode=importlib)."""

import sys
from pathlib import Path

TEST_DIR = Path(__file__).resolve().parent
PACKAGE_DIR = TEST_DIR.parent
for path in (str(TEST_DIR), str(PACKAGE_DIR)):
    if path not in sys.path:
        sys.path.insert(0, path)
