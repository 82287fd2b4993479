"""ament_python build script for udv_msgs_py (pip and colcon both use it)."""

from setuptools import find_packages, setup

package_name = "udv_msgs_py"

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
    description="The topic contract: every topic's name, type, units, frame, rate, QoS and publisher, and the conversions between domain dataclasses and standard ROS 2 messages.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            
        ],
    },
)
