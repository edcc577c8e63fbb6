from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_pd_controller"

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
    description="PD controller with gravity compensation as a pdsr controller plug-in.",
    license="Apache-2.0",
    entry_points={
        # `controller: pd_example` selects it (tsmc_node, the container, pdsr_offline, --batch)
        "pdsr_control.controllers": [
            "pd_example = pdsr_pd_controller.pd:PLUGIN",
        ],
        # its parameters (pd_example.*), known to every node, pdsr_offline and the docs
        "pdsr.parameters": [
            "pd_example = pdsr_pd_controller.pd:PARAMETER_SPECS",
        ],
    },
)
