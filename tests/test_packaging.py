"""ament packaging: package.xml (format 3, catkin_pkg), declared dependencies, entry points, colcon build.

The colcon test builds ``src/`` the way a ROS user would (plain, non-symlink ``colcon build``) into a
temp dir and loads the shipped policy, the shipped params and the node executables from the install
space, so "drops into a colcon workspace" is checked, not claimed.
"""
from __future__ import annotations

import ast
import importlib
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

catkin_pkg = pytest.importorskip("catkin_pkg.package")

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGES = ["khalasi_msgs_py", "khalasi_flow_sim", "khalasi_gpr", "khalasi_thrusters", "khalasi_policy",
            "khalasi_bringup"]
NODE_PACKAGES = {"khalasi_flow_sim": "flow_sim_node", "khalasi_gpr": "gpr_node",
                 "khalasi_thrusters": "thrusters_node", "khalasi_policy": "policy_node"}

# Third-party modules imported by the packages -> the rosdep key (checked against ros/rosdistro
# rosdep/python.yaml: each of these has a Debian/Ubuntu rule) or, for those with no key that resolves on
# Ubuntu 24.04, "pip:<distribution>", which package.xml must list in its pip-only comment.
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "sklearn": "python3-sklearn",
               "yaml": "python3-yaml", "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm",
               "pandas": "python3-pandas", "pytest": "python3-pytest", "pyproj": "python3-pyproj",
               "PIL": "python3-pil"}
PIP_ONLY = {"torch": "torch", "gymnasium": "gymnasium", "numba": "numba", "xarray": "xarray",
            "threadpoolctl": "threadpoolctl", "rosbags": "rosbags", "mcap": "mcap", "mcap_ros2": "mcap-ros2-support",
            "ray": "ray", "cf_xarray": "cf-xarray", "cftime": "cftime",
            "global_land_mask": "global-land-mask"}
# ROS packages are their own rosdep keys.
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "geometry_msgs", "nav_msgs",
                "sensor_msgs", "visualization_msgs", "rosgraph_msgs", "diagnostic_msgs", "ament_index_python"}


def _package(name):
    pkg = catkin_pkg.parse_package(str(SRC / name / "package.xml"))
    pkg.validate()
    return pkg


def _pip_only_listed(name) -> set[str]:
    text = (SRC / name / "package.xml").read_text()
    m = re.search(r"<!--\s*pip-only[^:]*:\s*([^.]*)\.", text)
    return {s.strip() for s in re.sub(r"\(.*?\)", "", m.group(1)).split(",")} if m else set()


def _imports(name) -> dict[str, set[str]]:
    """Top-level modules imported anywhere in the package (lazy imports included) -> importing files."""
    found: dict[str, set[str]] = {}
    for f in (SRC / name / name).rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            for m in mods:
                top = m.split(".")[0]
                if top not in sys.stdlib_module_names and top != name:
                    found.setdefault(top, set()).add(f.name)
    return found


def _console_scripts(name) -> list[str]:
    tree = ast.parse((SRC / name / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            return list(ast.literal_eval(node.value).get("console_scripts", []))
    return []


@pytest.mark.parametrize("name", PACKAGES)
def test_package_xml_is_valid_format3_ament_python(name):
    pkg = _package(name)
    assert pkg.name == name
    assert pkg.package_format == 3
    assert pkg.get_build_type() == "ament_python"
    assert (SRC / name / "resource" / name).is_file()  # the ament index marker setup.py installs


@pytest.mark.parametrize("name", PACKAGES)
def test_every_import_is_declared(name):
    pkg = _package(name)
    declared = {d.name for d in pkg.exec_depends + pkg.build_export_depends + pkg.test_depends}
    pip_listed = _pip_only_listed(name)
    problems = []
    for mod, files in sorted(_imports(name).items()):
        if mod in PIP_ONLY:
            if PIP_ONLY[mod] not in pip_listed:
                problems.append(f"{mod} ({sorted(files)}) is pip-only but not in package.xml's pip-only comment")
        elif mod in ROSDEP_KEYS or mod in ROS_PACKAGES or mod.startswith("khalasi_"):
            key = ROSDEP_KEYS.get(mod, mod)
            if key not in declared:
                problems.append(f"{mod} ({sorted(files)}) needs <exec_depend>{key}</exec_depend>")
        else:
            problems.append(f"{mod} ({sorted(files)}): unknown module, add it to ROSDEP_KEYS or PIP_ONLY")
    assert not problems, "\n".join(problems)
    # pip-only distributions are installed by the top-level pyproject (pinned).
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = project["dependencies"] + [d for extra in project.get("optional-dependencies", {}).values() for d in extra]
    pinned = {re.split(r"[=<>\[; ]", d)[0].lower() for d in deps}
    assert pip_listed <= pinned, f"pip-only but not pinned in pyproject.toml: {pip_listed - pinned}"


@pytest.mark.parametrize("name", PACKAGES)
def test_console_scripts_resolve(name):
    scripts = _console_scripts(name)
    if name in NODE_PACKAGES:
        assert any(s.startswith(NODE_PACKAGES[name] + " ") for s in scripts), scripts
    for spec in scripts:
        exe, target = (s.strip() for s in spec.split("="))
        mod, func = target.split(":")
        assert callable(getattr(importlib.import_module(mod), func)), spec


def test_pyproject_scripts_cover_every_node():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    targets = set(scripts.values())
    for name in PACKAGES:
        for spec in _console_scripts(name):
            assert spec.split("=")[1].strip() in targets, f"{spec} of {name} has no [project.scripts] entry"
    for target in targets:
        mod, func = target.split(":")
        assert callable(getattr(importlib.import_module(mod), func)), target


@pytest.mark.slow
def test_colcon_build_installs_nodes_policies_and_params(tmp_path):
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or shutil.which("colcon")
    if colcon is None:
        pytest.skip("colcon not installed (pip install colcon-common-extensions)")
    r = subprocess.run([colcon, "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(SRC),
                        "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
                        "--event-handlers", "console_direct-"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    install = tmp_path / "install"
    for name in PACKAGES:
        assert (install / name / "share" / "ament_index" / "resource_index" / "packages" / name).is_file()
        assert (install / name / "share" / name / "package.xml").is_file()
        for spec in _console_scripts(name):
            exe = install / name / "lib" / name / spec.split("=")[0].strip()
            assert exe.is_file() and os.access(exe, os.X_OK), exe
    # What `source install/setup.bash` would set: the install space first, nothing from this checkout.
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in sorted(install.glob("*/lib/python3*/site-packages")))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(str(install / n) for n in PACKAGES)
    probe = (
        "import json, ament_index_python as ai\n"
        "from khalasi_policy.policy import load_policy, SHIPPED_DIR\n"
        "from khalasi_policy.train import load_config\n"
        "from khalasi_bringup.mission import SHIPPED_PARAMS\n"
        "load_policy('khalasi'); load_policy('naive')\n"
        "cfg = SHIPPED_DIR.parent / 'configs' / 'khalasi.yaml'\n"
        "load_config(str(cfg))\n"
        "share = ai.get_package_share_directory('khalasi_bringup')\n"
        "print(json.dumps({'shipped': str(SHIPPED_DIR), 'params': str(SHIPPED_PARAMS), 'share': share,"
        " 'gpr_prefix': ai.get_package_prefix('khalasi_gpr')}))\n")
    r = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    import json

    got = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("shipped", "params", "share", "gpr_prefix"):
        assert Path(got[key]).resolve().is_relative_to(install.resolve()), (key, got[key])
    assert Path(got["params"]).is_file()
    assert (Path(got["share"]) / "config" / "mission.yaml").is_file()
    assert (Path(got["share"]) / "config" / "foxglove_layout.json").is_file()
    # The installed entry point runs (the bringup dispatcher needs no ROS graph).
    exe = install / "khalasi_bringup" / "lib" / "khalasi_bringup" / "khalasi_bringup"
    r = subprocess.run([str(exe), "--help"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "mission" in r.stdout, r.stdout + r.stderr
