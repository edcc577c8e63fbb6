"""Every test process and every process it starts keeps DDS on this machine.

The pytest process loads config/fastdds_local.xml before any test creates an rclpy context, and
the child processes inherit it (they copy ``os.environ``), whatever the calling shell had set
(a ``PDSR_NETWORK`` profile included). Tests that open a network pass
``dds_environment("IFACE,PEER", directory)`` to the processes concerned.
"""

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "scripts"))
from dds_profile import dds_environment

os.environ.update(dds_environment())
