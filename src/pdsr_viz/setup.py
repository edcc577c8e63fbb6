from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_viz"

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
        "Live view of a pdsr graph or a bag: a Foxglove WebSocket server relaying every topic "
        "raw, plus a 3D scene of the robot."
    ),
    license="Apache-2.0",
    entry_points={
        "pdsr.parameters": [
            "viz = pdsr_viz.config:PARAMETER_SPECS",
        ],
        "console_scripts": [
            "pdsr_viz = pdsr_viz.viz_node:main",
        ],
    },
)
