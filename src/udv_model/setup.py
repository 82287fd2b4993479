"""ament_python build script for udv_model (pip and colcon both use it)."""

from setuptools import find_packages, setup

package_name = "udv_model"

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
    description='Physical model of the unmanned deformable vehicle: paper numbers, derived parameters, COM slider electromechanics, 2-DOF and single-track vehicle models, fuzzy inference engine. Pure numpy, no rclpy.',
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            
        ],
    },
)
