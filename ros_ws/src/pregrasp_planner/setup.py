from setuptools import find_packages, setup

package_name = "pregrasp_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # The default parameters (every value = its config's default), for --params-file.
        ("share/" + package_name + "/config", ["config/params.yaml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description="Pre-grasp rotation planning for transport tasks, with ROS 2 action-server nodes.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            "transition_selector = pregrasp_planner.nodes.transition_selector:main",
            "rotation_planner = pregrasp_planner.nodes.rotation_planner:main",
            "reach_planner = pregrasp_planner.nodes.reach_planner:main",
            "transport_planner = pregrasp_planner.nodes.transport_planner:main",
            "orchestrator = pregrasp_planner.nodes.orchestrator:main",
        ],
    },
)
