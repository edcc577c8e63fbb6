from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_sim"

setup(
    name=PACKAGE_NAME,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
        ("share/" + PACKAGE_NAME, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="pdsr developers",
    maintainer_email="pdsr@example.org",
    description=(
        "Plant simulator of the PDSR on a variable-slope plane: Lagrangian model, slope "
        "profiles, plant_node and slope_scheduler_node."
    ),
    license="Apache-2.0",
    entry_points={
        # What this package's nodes declare (pdsr_common.parameter_registry: the project's
        # unknown-key check and docs/parameters.md).
        "pdsr.parameters": [
            "plant = pdsr_sim.simulator:PLANT_NODE_SPECS",
            "slope_scheduler = pdsr_sim.slope_profiles:SLOPE_SCHEDULER_SPECS",
        ],
        "console_scripts": [
            "plant_node = pdsr_sim.plant_node:main",
            "slope_scheduler_node = pdsr_sim.slope_scheduler_node:main",
        ],
    },
)
