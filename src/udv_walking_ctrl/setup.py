"""ament_python build script for udv_walking_ctrl (pip and colcon both use it)."""

from setuptools import find_packages, setup

package_name = "udv_walking_ctrl"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # the shipped default levels (udv levels train --samples 100000 --seed 1)
    package_data={package_name: ["data/levels_default.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="UDV stability stack maintainers",
    maintainer_email="udv-stack@example.com",
    description='Walking stability controller (paper section 4.2 (1-3), 5.2): K-means stability grading, variable-universe fuzzy control and ADRC of the X and Y COM sliders.',
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            'udv_walking_ctrl = udv_walking_ctrl.node:main'
        ],
    },
)
