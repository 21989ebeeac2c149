from setuptools import setup

package_name = "khalasi_bringup"

# ament_python package: `colcon build` installs the marker and package.xml so
# ament_index finds it; plain pip users install everything from the top-level
# pyproject.toml instead.
setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Khalasi developers",
    maintainer_email="khalasi@example.org",
    description="Mission runner, MCAP record / replay / analysis for Khalasi.",
    license="Apache-2.0",
)
