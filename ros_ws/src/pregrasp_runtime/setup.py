from setuptools import find_packages, setup

package_name = "pregrasp_runtime"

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
    description="The one process loop of every node of the pre-grasp planner graph (spin, "
                "signals, exit codes).",
    license="BSD-3-Clause",
)
