from setuptools import find_packages, setup

package_name = "pregrasp_viewer"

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
    description="A 3D view of a fetch in the browser (viser): live from the graph or replayed "
                "from its MCAP recording.",
    license="BSD-3-Clause",
)
