from setuptools import setup

package_name = "khalasi_msgs_py"

# ament_python package for a colcon workspace (`colcon build`, symlinked or not); plain pip users
# install all six packages from the top-level pyproject.toml instead.  Shipped data files are
# package data (found next to the modules, as in the pip install) and, where a user passes them
# to a node by path, also installed under share/<package>/.
setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Khalasi developers",
    maintainer_email="khalasi@example.org",
    description=("The Khalasi interface contract: topic names, message types, QoS, frames "
                 "and numpy/message conversions."),
    license="Apache-2.0",
)
