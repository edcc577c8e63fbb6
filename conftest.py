"""For every test directory: keep DDS on this machine and load the project's test harness.

The pytest process loads config/fastdds_local.xml before any test creates an rclpy context, and
the child processes inherit it (they copy ``os.environ``), whatever the calling shell had set
(a ``PDSR_NETWORK`` profile included). Tests that open a network pass
``dds_environment("IFACE,PEER", directory)`` to the processes concerned. The harness is
pdsr_common.testing (processes stopped by PID, domains claimed by lock, the ros markers).
"""

import importlib.util
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "scripts"))
from dds_profile import dds_environment

os.environ.update(dds_environment())

if importlib.util.find_spec("pdsr_common") is None:
    # Not built or not sourced yet: the sources serve the (pure-Python) harness.
    sys.path.insert(0, str(Path(__file__).resolve().parent / "src" / "pdsr_common"))

pytest_plugins = ["pdsr_common.testing"]
