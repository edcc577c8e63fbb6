from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_common"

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
        "Infrastructure shared by the pdsr nodes and a robot driver: parameter specs and their "
        "ROS declaration, stream QoS, spin loop, node main() and diagnostics helpers."
    ),
    license="Apache-2.0",
    entry_points={
        # The run-wide parameters, for the project's unknown-key check and docs/parameters.md
        # (pdsr_common.parameter_registry).
        "pdsr.parameters": [
            "run = pdsr_common.run_parameters:RUN_PARAMETER_SPECS",
        ],
    },
)
