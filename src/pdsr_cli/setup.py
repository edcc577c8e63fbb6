from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_cli"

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
        "A ros2 command for installs without ros2cli: run, topic, node, param and bag verbs "
        "with the real CLI's syntax and output shape."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "ros2 = pdsr_cli.main:main",
        ],
    },
)
