from glob import glob

from setuptools import setup

package_name = "khalasi_policy"

# ament_python package for a colcon workspace (`colcon build`, symlinked or not); plain pip users
# install all six packages from the top-level pyproject.toml instead.  Shipped data files are
# package data (found next to the modules, as in the pip install) and, where a user passes them
# to a node by path, also installed under share/<package>/.
setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name, package_name + ".planning", package_name + ".oracle",
              package_name + ".report"],
    package_data={package_name: ["policies/*.pt", "policies/*.yaml", "policies/*.json", "configs/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/configs", sorted(glob(package_name + "/configs/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Khalasi developers",
    maintainer_email="khalasi@example.org",
    description="Navigation environment, rewards, CNN+SAC training, evaluation, baselines and the policy node.",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "policy_node = khalasi_policy.node:main",
        "train = khalasi_policy.train:main",
        "evaluate = khalasi_policy.evaluate:main",
    ]},
)
