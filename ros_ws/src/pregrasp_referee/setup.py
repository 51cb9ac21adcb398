from setuptools import find_packages, setup

package_name = "pregrasp_referee"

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
    description="Independent validators of the pre-grasp planner's paths (ROS-free, shares no "
                "code with the planner).",
    license="BSD-3-Clause",
)
