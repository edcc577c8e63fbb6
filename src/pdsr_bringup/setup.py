from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_bringup"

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
        "Component container: the plant, slope scheduler, controller and recorder nodes in one "
        "process, served by one wait-set loop."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "container = pdsr_bringup.container:main",
        ],
    },
)
