from setuptools import find_packages, setup

package_name = "wam_sim"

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
    description="The kinematic WAM simulator node and the MCAP recorder of the pre-grasp planner.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "sim_node = wam_sim.sim_node:main",
            "recorder_node = wam_sim.recorder_node:main",
        ],
    },
)
