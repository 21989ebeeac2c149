"""A mission's node parameters: the parameters file, what the seed and the policy derive, the sensor waits.

Pure functions of files, flows and env configs (no ROS, no processes): the runner writes their
result as each node's ``--params-file``.
"""
from __future__ import annotations

import copy
from pathlib import Path

import yaml

from .mission_types import EpisodeSetup, MissionError

SHIPPED_PARAMS = Path(__file__).parent / "config" / "mission.yaml"

#: a params-file block for every node in every namespace
ALL_NODES = "/**"


def _node_key(key) -> str:
    """A params-file key -> the node it addresses here: ``/**/gpr`` (any namespace) and ``gpr`` -> ``gpr``."""
    k = str(key)
    return k[len(ALL_NODES) + 1:] if k.startswith(ALL_NODES + "/") else k


def load_params(path=None) -> dict:
    """A parameters file as {node name: {"ros__parameters": ...}}; ``/**/node`` keys read as ``node``."""
    p = Path(path) if path else SHIPPED_PARAMS
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except (OSError, yaml.YAMLError) as e:
        raise MissionError(f"cannot read parameters file {p}: {e}") from None
    if not isinstance(data, dict):
        raise MissionError(f"{p}: expected a mapping of node names to ros__parameters")
    out = {}
    for key, block in data.items():
        if not isinstance(block, dict) or "ros__parameters" not in block:
            raise MissionError(f"{p}: node {key!r} needs a 'ros__parameters' mapping")
        node = _node_key(key)
        if node in out:
            raise MissionError(f"{p}: node {node!r} appears twice (as {node!r} and {ALL_NODES}/{node})")
        out[node] = block
    return out


def write_params(path: Path, params: dict) -> None:
    """Write ``params`` with ``/**/node`` keys, so every block applies in any namespace (``-r __ns:=/boat1``)."""
    keyed = {(k if k == ALL_NODES or k.startswith("/") else f"{ALL_NODES}/{k}"): v for k, v in params.items()}
    Path(path).write_text("# written by python -m khalasi_bringup mission\n" + yaml.safe_dump(keyed, sort_keys=False))


def get_param(params: dict, node: str, key: str, default=None):
    for block in (params.get(node), params.get(ALL_NODES)):
        rp = (block or {}).get("ros__parameters") or {}
        if key in rp:
            return rp[key]
    return default


def episode_setup(flow, env_cfg, seed: int, index: int = 0) -> EpisodeSetup:
    """The env's own episode i for ``seed``: start, goal, start phase and heading."""
    from khalasi_policy.env import NavigationCore

    core = NavigationCore([flow], 1, env_cfg)
    core.reset([0], seeds=[int(seed)], episode_index=[int(index)])
    return EpisodeSetup(int(index), int(seed), (float(core.start[0, 0]), float(core.start[0, 1])),
                        (float(core.goal[0, 0]), float(core.goal[0, 1])), float(core.t0[0]),
                        float(core.state.yaw[0]))


# Wall seconds the GPR and policy nodes wait for a pose's measured sample before going on without it.
# In a lockstep graph the flow sim answers every pose on flow/measured, with a sample or with its explicit
# "no sample" (dropout, no water), so the wait is never waited out and may be long: a loaded machine then
# cannot make a node fly without a late sample (with 0.25 s a CI run's graph once left the domain a step
# after the env did), and a lossy sensor costs no wall time.  Realtime keeps the short wait: a real
# sensor driver may say nothing for a lost sample.
LOSSLESS_MEASUREMENT_WAIT_S = 2.0
LOSSY_MEASUREMENT_WAIT_S = 0.25


def sensor_waits(base: dict, overrides: dict | None = None) -> dict:
    """The waits for the measured sample, chosen by whether the graph can lose one (see above)."""
    merged = merge_params(base, {}, overrides)
    lockstep = str(get_param(merged, "thrusters", "mode", "lockstep")) == "lockstep"
    wait = LOSSLESS_MEASUREMENT_WAIT_S if lockstep else LOSSY_MEASUREMENT_WAIT_S
    # the policy hears of a dry pose's grid only after the GPR's wait, then waits its own
    return {"gpr": {"measurement_wait": wait},
            "policy": {"measurement_wait": wait, "input_timeout": 2 * wait + 2.0}}


def derived_params(flow_name: str, flow, env_cfg, setup: EpisodeSetup, odom_listeners: int = 4,
                   sensor: dict | None = None) -> dict:
    """Node parameters the seed, the flow and the policy's env config decide (plus ``sensor_waits``'s)."""
    v = env_cfg.vessel
    b = [float(x) for x in flow.bounds]
    g = env_cfg.gpr
    out = {
        "thrusters": {"start_x": setup.start[0], "start_y": setup.start[1], "start_yaw": setup.yaw,
                      "goal_x": setup.goal[0], "goal_y": setup.goal[1],
                      "x_min": b[0], "x_max": b[1], "y_min": b[2], "y_max": b[3],
                      "control_dt": float(env_cfg.dt), "max_steps": int(env_cfg.max_steps),
                      "goal_radius": float(env_cfg.goal_radius), "max_episodes": 1,
                      "wait_odom_subscribers": int(odom_listeners),
                      # the recorder (energy is not latched; odom having matched it does not mean energy has)
                      "wait_energy_subscribers": 1,
                      "max_thrust": float(v.max_thrust), "mass": float(v.mass),
                      "surge_damping": float(v.surge_damping), "arm": float(v.arm),
                      "yaw_inertia": float(v.yaw_inertia), "yaw_damping": float(v.yaw_damping),
                      "kinematic": bool(v.kinematic), "battery_voltage": float(v.battery_voltage),
                      "motor_resistance": float(v.motor_resistance)},
        "flow_sim": {"flow": flow_name, "time_offset": setup.t0, "seed": int(setup.seed) % (2**31 - 1),
                     "noise_std": float(env_cfg.sensor_noise), "map_resolution": float(env_cfg.chart_resolution)},
        "gpr": {"grid_size": int(g.grid_size), "extent": float(g.extent), "t_limit": int(g.t_limit),
                "length_scale": [float(x) for x in g.length_scale],
                "signal_std": [float(x) for x in g.signal_std], "noise_std": [float(x) for x in g.noise_std]},
        "policy": {},
    }
    for node, vals in (sensor or {}).items():
        out[node].update(vals)
    return out


def merge_params(base: dict, derived: dict, overrides: dict | None = None) -> dict:
    """``base`` (the file) wins over ``derived``; ``overrides`` (CLI) win over both."""
    out = copy.deepcopy(base)
    for node, vals in derived.items():
        rp = out.setdefault(node, {}).setdefault("ros__parameters", {})
        for k, val in vals.items():
            rp.setdefault(k, val)
    for node, vals in (overrides or {}).items():
        out.setdefault(node, {}).setdefault("ros__parameters", {}).update(vals)
    return out
