from setuptools import find_packages, setup

package_name = "wam_description"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["models/*.urdf", "scenes/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description="The WAM + BarrettHand model and the kitchen scenes of the pre-grasp planner "
                "(ROS-free).",
    license="BSD-3-Clause",
)
