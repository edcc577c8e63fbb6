"""docs/parameters.md is generated from the installed schemas and must be current."""

from __future__ import annotations

from pdsr_common.parameter_docs import main, render
from pdsr_common.parameter_registry import registered_schemas
from repo_paths import REPO_ROOT

DOCS = REPO_ROOT / "docs" / "parameters.md"


def test_every_package_registers_its_schema():
    # src/ and the example packages of examples/ (setup.sh builds both)
    assert set(registered_schemas()) == {"run", "controller", "plant", "slope_scheduler",
                                         "recorder", "pd_example", "my_driver", "viz"}


def test_the_committed_parameter_page_is_current():
    assert main(["--check", str(DOCS)]) == 0, (
        "docs/parameters.md is stale: python -m pdsr_common.parameter_docs --write "
        "docs/parameters.md")


def test_every_parameter_is_listed_once():
    page = render(registered_schemas())
    for specs in registered_schemas().values():
        for spec in specs:
            assert page.count(f"| `{spec.name}` |") == 1, spec.name
