"""``python -m khalasi_bringup COMMAND ...``: mission, record, replay, analyze, reindex, info."""
from __future__ import annotations

import sys

COMMANDS = {
    "mission": ("khalasi_bringup.mission", "run a whole mission through the node graph, record it, summarise"),
    "record": ("khalasi_bringup.recorder", "record topics into a rosbag2 MCAP bag"),
    "replay": ("khalasi_bringup.replay", "republish a bag with its timing and /clock"),
    "analyze": ("khalasi_bringup.analysis", "success, energy, path length, plots of a bag (no ROS)"),
    "reindex": ("khalasi_bringup.bag_tools", "rebuild a killed recorder's bag (summary, metadata.yaml)"),
    "info": ("khalasi_bringup.bag_tools", "what ros2 bag info shows"),
}


def usage() -> str:
    rows = "\n".join(f"  {k:<8} {v[1]}" for k, v in COMMANDS.items())
    return f"usage: python -m khalasi_bringup COMMAND [ARGS]  (COMMAND -h for help)\n\n{rows}\n"


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] in ("-h", "--help") or argv[1] not in COMMANDS:
        sys.stdout.write(usage())
        return 0 if len(argv) >= 2 and argv[1] in ("-h", "--help") else 2
    import importlib

    cmd = argv[1]
    mod = importlib.import_module(COMMANDS[cmd][0])
    sub_argv = [f"{argv[0]} {cmd}"] + argv[2:]
    if cmd in ("reindex", "info"):
        return int(mod.main(sub_argv, command=cmd) or 0)
    return int(mod.main(sub_argv) or 0)


if __name__ == "__main__":
    sys.exit(main())
