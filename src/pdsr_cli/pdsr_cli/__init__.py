"""pdsr_cli: a ``ros2`` command for installs without ros2cli (see pdsr_cli.main)."""
