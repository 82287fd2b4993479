"""ament_python build script for udv_steering_ctrl (pip and colcon both use it)."""

from setuptools import find_packages, setup

package_name = "udv_steering_ctrl"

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
    description='Fuzzy-PID steady-state steering stability controller (paper section 4.2-2, Table 2) driving the X COM slider.',
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            'udv_steering_ctrl = udv_steering_ctrl.node:main'
        ],
    },
)
