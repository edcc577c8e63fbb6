from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_driver"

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
        "The PDSR driver contract as code: ROS-free driver core and a thin rclpy node base "
        "for robot drivers and the simulator."
    ),
    license="Apache-2.0",
    entry_points={
        # What a driver node on the node base declares (pdsr_common.parameter_registry: the
        # project's unknown-key check and docs/parameters.md), so that a robot's install without
        # the simulator knows the actuator.* and plant.* keys its driver reads.
        "pdsr.parameters": [
            "driver = pdsr_driver.config:DRIVER_PARAMETER_SPECS",
        ],
        "console_scripts": [
            "example_driver = pdsr_driver.example_driver:main",
        ],
    },
)
