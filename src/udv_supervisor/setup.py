"""ament_python build script for udv_supervisor (pip and colcon both use it)."""

from setuptools import find_packages, setup

package_name = "udv_supervisor"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="UDV stability stack maintainers",
    maintainer_email="udv-stack@example.com",
    description='Upper-level hybrid automaton (paper section 4.1) that selects the mode Q1-Q4, arbitrates slider commands and (de)activates the controllers; plus the udv command line: launcher, recorder, library loop.',
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            'udv_supervisor = udv_supervisor.node:main',
            'udv_recorder = udv_supervisor.recorder_node:main',
            'udv_foxglove = udv_supervisor.foxglove_node:main',
            'udv_compose = udv_supervisor.compose:main',
            'udv = udv_supervisor.cli:main'
        ],
    },
)
