from setuptools import find_packages, setup

PACKAGE_NAME = "my_pdsr_driver"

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
    maintainer="you",
    maintainer_email="you@example.org",
    description="Template of a pdsr robot driver (docs/driver-contract.md).",
    license="Apache-2.0",
    entry_points={
        # ros2 run my_pdsr_driver my_driver --ros-args --params-file ...
        "console_scripts": [
            "my_driver = my_pdsr_driver.driver:main",
        ],
        # the driver's own parameters (my_driver.*): known to every node of a run sharing a
        # parameter file, and listed in the workspace's docs/parameters.md; a ROS-free module,
        # since every tool that checks a parameter file loads it
        "pdsr.parameters": [
            "my_driver = my_pdsr_driver.parameters:PARAMETER_SPECS",
        ],
    },
)
