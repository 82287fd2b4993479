"""ament_python build script for udv_sim_bridge (pip and colcon both use it)."""

from setuptools import find_packages, setup

package_name = "udv_sim_bridge"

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
    description='Simulated plant standing in for the lower computer: vehicle, COM sliders, sensors with seeded noise, lockstep and real-time clocks; and the scenario driver.',
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            'udv_sim_bridge = udv_sim_bridge.node:main',
            'udv_driver = udv_sim_bridge.driver_node:main'
        ],
    },
)
