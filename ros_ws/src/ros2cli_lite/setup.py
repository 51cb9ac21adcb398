from setuptools import find_packages, setup

package_name = "ros2cli_lite"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description="The parts of ros2cli and rosbag2 this project's users need, for installs "
                "without them (scripts/bin/ros2, scripts/replay).",
    license="BSD-3-Clause",
)
