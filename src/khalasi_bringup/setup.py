from glob import glob

from setuptools import setup

package_name = "khalasi_bringup"

# ament_python package for a colcon workspace (`colcon build`, symlinked or not); plain pip users
# install all six packages from the top-level pyproject.toml instead.  Shipped data files are
# package data (found next to the modules, as in the pip install) and, where a user passes them
# to a node by path, also installed under share/<package>/.
setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    package_data={package_name: ["config/*.yaml", "config/*.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob(package_name + "/config/*.yaml")
                                                     + glob(package_name + "/config/*.json"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Khalasi developers",
    maintainer_email="khalasi@example.org",
    description="Mission runner, MCAP record / replay / analysis for Khalasi.",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "khalasi_bringup = khalasi_bringup.__main__:main",
        "mission = khalasi_bringup.mission:main",
        "record = khalasi_bringup.recorder:main",
        "chart_node = khalasi_bringup.chart_node:main",
        "replay = khalasi_bringup.replay:main",
        "analyze = khalasi_bringup.analysis:main",
    ]},
)
