from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_bag"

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
        "Record every topic to rosbag2 MCAP bags, replay, inspect and repair them."
    ),
    license="Apache-2.0",
    entry_points={
        # What this package's nodes declare (pdsr_common.parameter_registry: the project's
        # unknown-key check and docs/parameters.md).
        "pdsr.parameters": [
            "recorder = pdsr_bag.recorder_config:PARAMETER_SPECS",
        ],
        "console_scripts": [
            "bag_recorder = pdsr_bag.bag_recorder:main",
            "bag_player = pdsr_bag.bag_player:main",
            "bag_info = pdsr_bag.bag_info:main",
            "bag_reindex = pdsr_bag.bag_reindex:main",
        ],
    },
)
