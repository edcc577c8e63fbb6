"""docs/parameters.md is generated from the installed schemas and must be current."""

from __future__ import annotations

from pdsr_common.parameter_docs import main, render
from pdsr_common.parameter_registry import registered_schemas
from repo_paths import REPO_ROOT

DOCS = REPO_ROOT / "docs" / "parameters.md"


def test_every_package_registers_its_schema():
    # src/ and the example packages of examples/ (setup.sh builds both)
    assert set(registered_schemas()) == {"run", "controller", "driver", "plant",
                                         "slope_scheduler", "recorder", "pd_example",
                                         "my_driver", "viz"}


def test_a_name_several_components_declare_has_one_spec():
    # the page lists each name once, under its first component: the others must declare the
    # very same parameter (default, range, unit, description), e.g. plant_node and the driver
    # base both declaring the driver's plant.* and actuator.* keys
    specs: dict = {}
    for component, schema in registered_schemas().items():
        for spec in schema:
            specs.setdefault(spec.name, {})[component] = spec
    differing = {name: sorted(by) for name, by in specs.items()
                 if any(spec != next(iter(by.values())) for spec in by.values())}
    assert not differing, differing


def test_the_committed_parameter_page_is_current():
    assert main(["--check", str(DOCS)]) == 0, (
        "docs/parameters.md is stale: python -m pdsr_common.parameter_docs --write "
        "docs/parameters.md")


def test_every_parameter_is_listed_once():
    page = render(registered_schemas())
    for specs in registered_schemas().values():
        for spec in specs:
            assert page.count(f"| `{spec.name}` |") == 1, spec.name
