"""Finished evaluation chunks kept on disk, so a long benchmark resumes where it stopped.

Each finished chunk (one controller's episodes ``first .. first + n - 1`` of one
case, under one env override) is appended as one JSON line to ``chunks.jsonl``
in the output folder as soon as it is done.  A rerun with the same arguments
skips the chunks already there; a run that adds a policy reuses the
baselines' chunks (A* is the slow one).  A chunk's key names everything its
records depend on: the case (name, flow, layout, seed, inflow), the
controller, and for a policy file the SHA-256 of its bytes (so a retrained
policy under the same name is flown again), the episode range, the step limit
and the env override.  A truncated last line (a killed run) is ignored.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, is_dataclass
from pathlib import Path


def controller_fingerprint(spec: str) -> str:
    """``spec`` plus, where it names a policy file (shipped name or path), the first 16 hex of its SHA-256."""
    from .policy import SHIPPED_DIR

    for p in (Path(spec), SHIPPED_DIR / f"{spec}.pt"):
        try:
            if p.is_file():
                return f"{spec}@{hashlib.sha256(p.read_bytes()).hexdigest()[:16]}"
        except (OSError, ValueError):
            pass
    return spec


def chunk_key(task: dict, fingerprint: str) -> str:
    """The canonical key of a :func:`khalasi_policy.generalisation.run_chunk` task (its kwargs), with
    ``fingerprint`` its controller's :func:`controller_fingerprint`."""
    case = task["case"]
    blob = {"case": asdict(case) if is_dataclass(case) else case, "controller": fingerprint,
            "first": int(task["first"]), "n": int(task["n"]), "max_steps": task.get("max_steps"),
            "env": task.get("env") or {}, "tag": task.get("tag") or {}}
    return json.dumps(blob, sort_keys=True, default=float)


class ChunkStore:
    """``path`` (JSON lines of {"key", "records", "seconds"}): :meth:`get` a done chunk, :meth:`put` a new one."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._done: dict[str, tuple[list, float]] = {}
        self._fp: dict[str, str] = {}
        self._cut = False           # the file ends inside a line (a kill): the next put starts a new one
        self.hits = 0               # chunks :meth:`get` found (read back instead of flown)
        if self.path.exists():
            text = self.path.read_text()
            self._cut = bool(text) and not text.endswith("\n")
            for line in text.splitlines():
                try:
                    row = json.loads(line)
                    self._done[row["key"]] = (row["records"], float(row["seconds"]))
                except (ValueError, KeyError, TypeError):
                    continue            # a line cut short by a kill: that chunk runs again

    def key(self, task: dict) -> str:
        ctl = task["controller"]
        if ctl not in self._fp:             # hash a policy file once per store, not once per chunk
            self._fp[ctl] = controller_fingerprint(ctl)
        return chunk_key(task, self._fp[ctl])

    def items(self):
        """(key as a dict, records) of every stored chunk, in the order first stored."""
        return [(json.loads(k), recs) for k, (recs, _) in self._done.items()]

    def get(self, task: dict):
        """(records, seconds) of a done chunk, or None."""
        done = self._done.get(self.key(task))
        self.hits += done is not None
        return done

    def put(self, task: dict, result) -> tuple[list, float]:
        """Append a finished chunk; returns it as a rerun will read it back (JSON types), so a
        resumed run and an uninterrupted one summarise the same values."""
        records, seconds = result
        k = self.key(task)
        line = json.dumps({"key": k, "records": records, "seconds": float(seconds)}, default=_plain)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a") as f:
            f.write(("\n" if self._cut else "") + line + "\n")
        self._cut = False
        row = json.loads(line)
        self._done[k] = (row["records"], row["seconds"])
        return self._done[k]


def _plain(x):
    """numpy scalars and arrays as JSON (ints stay ints)."""
    import numpy as np

    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return float(x)
