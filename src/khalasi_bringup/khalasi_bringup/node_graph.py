"""The node processes of a mission's graph, started, watched, respawned and stopped together.

Also the fleet's namespaces and how a contract topic resolves in one.
"""
from __future__ import annotations

import json
import os
import re
import shlex
import signal
import time
from pathlib import Path

from khalasi_msgs_py.supervision import NodeProcess

from .mission_types import MissionError


def _display(argv: list[str], cwd: Path) -> str:
    shown = ["python" if i == 0 else a for i, a in enumerate(argv)]
    out = []
    for a in shown:
        try:
            p = Path(a)
            if p.is_absolute() and p.exists() and p.resolve().is_relative_to(cwd.resolve()):
                a = os.path.relpath(p, cwd)
        except (OSError, ValueError):
            pass
        out.append(shlex.quote(a))
    return " ".join(out)


class Graph:
    """The node processes of one episode, started and stopped together."""

    def __init__(self, log_dir: Path, env: dict, echo=print, respawn=()):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.procs: dict[str, object] = {}
        self.commands: dict[str, str] = {}
        self.argvs: dict[str, list[str]] = {}
        self.echo = echo
        self.respawn = set(respawn)          # base node names (gpr, policy) restarted when they die
        self.events: list[dict] = []         # respawns, written to logs/events.json as they happen
        self.t0 = time.monotonic()

    def start(self, name: str, argv: list[str]) -> None:
        full_env = dict(os.environ)
        full_env.update(self.env)
        full_env.setdefault("PYTHONUNBUFFERED", "1")
        self.commands[name] = _display(argv, Path.cwd())
        self.argvs[name] = list(argv)
        self.echo(f"  $ {self.commands[name]}")
        n = sum(e["node"] == name for e in self.events)
        self.procs[name] = NodeProcess(argv, full_env, self.log_dir / (f"{name}.log" if not n else f"{name}.{n}.log"))

    def dead(self) -> list[str]:
        return [n for n, p in self.procs.items() if not p.alive]

    def tail(self, name: str, n: int = 15) -> str:
        text = self.procs[name].log_text().rstrip().splitlines()
        return "\n".join("    | " + line for line in text[-n:])

    def check_alive(self) -> None:
        for name in self.dead():
            rc = self.procs[name].returncode
            base = re.sub(r"^boat\d+_", "", name)
            if base in self.respawn:
                self.events.append({"event": "respawn", "node": name, "exit_code": rc,
                                    "wall_s": round(time.monotonic() - self.t0, 3)})
                (self.log_dir / "events.json").write_text(json.dumps(self.events, indent=1))
                self.echo(f"node {name} died with exit code {rc}: respawning it (--respawn)")
                self.procs[name].stop(timeout=0.1)
                self.start(name, self.argvs[name])
                continue
            hint = ("; the bag recorded so far is recovered by `python -m khalasi_bringup reindex BAG`"
                    if base == "recorder" else "")
            err = MissionError(f"node {name} ({self.commands[name]}) died with exit code {rc}{hint}; "
                               f"last log lines:\n{self.tail(name)}")
            err.node, err.exit_code = name, rc
            raise err

    def stop(self, names=None, timeout: float = 10.0) -> dict[str, int | None]:
        names = [n for n in (names or list(self.procs)) if n in self.procs]
        for n in names:                       # signal all first: they shut down in parallel
            p = self.procs[n]
            if p.alive:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except (ProcessLookupError, PermissionError):
                    pass
        deadline = time.monotonic() + timeout
        for n in names:                       # then wait; stop() escalates (SIGTERM, SIGKILL) only if needed
            try:
                self.procs[n].proc.wait(max(0.0, deadline - time.monotonic()))
            except Exception:  # noqa: BLE001 - subprocess.TimeoutExpired
                pass
        return {n: self.procs[n].stop(timeout=2.0) for n in names}


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def fleet_namespaces(n: int) -> list[str]:
    """Namespaces of a fleet of ``n``: none for one boat (the solo graph), ``boat1`` ... otherwise."""
    return [""] if n == 1 else [f"boat{i + 1}" for i in range(n)]


def topic_in(ns: str, name: str) -> str:
    """A contract topic (``odom`` or ``/odom``) as it resolves in namespace ``ns`` (``/clock`` stays absolute)."""
    if name == "/clock":
        return name
    rel = name.lstrip("/")
    return f"/{ns}/{rel}" if ns else f"/{rel}"
