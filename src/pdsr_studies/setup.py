from setuptools import find_packages, setup

PACKAGE_NAME = "pdsr_studies"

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
        "Studies of the PDSR without ROS: the offline runner pdsr_offline (plant, slope and "
        "controller in one process), its Monte Carlo and sweep batches, the offline bag, the "
        "metrics and pdsr_plot (figures and metrics of bags and studies)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "pdsr_offline = pdsr_studies.offline:main",
            "pdsr_plot = pdsr_studies.plot:main",
        ],
    },
)
