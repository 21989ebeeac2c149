"""What the mission runner checks before any node starts or any folder is made.

Every mistake is a :class:`khalasi_msgs_py.cli.UsageError` whose message names
the argument and what it allows; ``mission`` prints it as one line and exits 2.
Node parameters (from ``--params`` or ``--set``) are checked against the node's
own parameter table the way rclpy would check them at start-up
(:func:`khalasi_msgs_py.node_utils.check_parameter`), so ``--set
thrusters.max_steps=abc`` fails here, not after five processes have started.
"""
from __future__ import annotations

import copy
import importlib
from pathlib import Path

from khalasi_msgs_py.cli import UsageError

#: the node modules whose ``PARAMETERS`` tables the params file and ``--set`` may address
NODE_MODULES = {"flow_sim": "khalasi_flow_sim.node", "gpr": "khalasi_gpr.node", "policy": "khalasi_policy.node",
                "thrusters": "khalasi_thrusters.node"}


def parameter_tables() -> dict[str, dict]:
    """{node name: its PARAMETERS table}."""
    return {name: importlib.import_module(mod).PARAMETERS for name, mod in NODE_MODULES.items()}


def check_node_params(params: dict | None, source: str, nested: bool = False) -> dict:
    """A checked copy of ``{node: {param: value}}`` (``nested``: ``{node: {"ros__parameters": {...}}}``).

    Ints given for float parameters are widened (rclpy would refuse them);
    ``source`` (``--set``, ``--params FILE``) starts the message.
    """
    from khalasi_msgs_py.node_utils import check_parameter

    out = copy.deepcopy(params or {})
    tables = parameter_tables()
    for node, block in out.items():
        if node not in tables:
            if nested and str(node).startswith("/"):     # a "/**" block applies to every node
                continue
            raise UsageError(f"{source}: unknown node {node!r}; allowed: {', '.join(tables)}")
        values = block.get("ros__parameters", {}) if nested else block
        for name, value in list(values.items()):
            try:
                values[name] = check_parameter(tables[node], name, value)
            except ValueError as e:
                raise UsageError(f"{source}: {node}.{e}") from None
    return out


def check_flow(name: str):
    """The flow ``--flow`` names, built (a cold cylinder cache takes ~30 s), or UsageError."""
    from khalasi_flow_sim import FlowError, make_flow

    try:
        return make_flow(name)
    except (FlowError, ValueError, OSError) as e:
        raise UsageError(f"argument --flow: {e}") from None


def check_policy(spec: str):
    """``(controller, env_cfg, label)`` for ``--policy`` (or the params file's), or UsageError."""
    from khalasi_policy.pilot import load_controller

    try:
        return load_controller(spec)
    except Exception as e:  # noqa: BLE001 - PolicyLoadError, a torch error on a foreign file: say it plainly
        raise UsageError(f"argument --policy: cannot load {spec!r}: {e}; allowed: khalasi, naive, go_to_goal, "
                         "drift or a policy file") from None


def check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UsageError(f"argument --out: {out} exists and is not an empty folder; allowed: a new folder")


__all__ = ["NODE_MODULES", "UsageError", "check_flow", "check_node_params", "check_out", "check_policy",
           "parameter_tables"]
