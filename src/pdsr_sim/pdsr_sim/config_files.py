"""The parameter-file loader, :mod:`pdsr_common.config_files` (kept here by name: the tests and
the scripts import it from pdsr_sim; pdsr_offline, the nodes' start-up check and
scripts/run_scenario.sh use the same module through pdsr_common)."""

from pdsr_common.config_files import (  # noqa: F401
    LAYERS_FILE,
    PARAMETERS_KEY,
    base_config_files,
    check_parameter_files,
    flatten,
    load_parameter_file,
    load_parameter_files,
)
