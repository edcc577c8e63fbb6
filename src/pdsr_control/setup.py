from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_control"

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
        "Terminal sliding mode controller (with disturbance observer) and SMC baseline for the "
        "PDSR on a variable-slope plane; ROS-free core and the tsmc_node."
    ),
    license="Apache-2.0",
    entry_points={
        # What this package's nodes declare (pdsr_common.parameter_registry: the project's
        # unknown-key check and docs/parameters.md).
        "pdsr.parameters": [
            "controller = pdsr_control.parameters:PARAMETER_SPECS",
        ],
        # The control laws that `controller:` selects (pdsr_control.plugins,
        # docs/controllers.md); other packages add theirs to the same group.
        "pdsr_control.controllers": [
            "tsmc = pdsr_control.plugins:TSMC",
            "smc = pdsr_control.plugins:SMC",
        ],
        "console_scripts": [
            "tsmc_node = pdsr_control.tsmc_node:main",
        ],
    },
)
