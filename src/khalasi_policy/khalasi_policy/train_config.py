"""The training configuration file: finding it, reading it, and the typed ``train:`` section.

A training config is YAML with the top-level keys ``name``, ``flows``, ``env``
(:class:`~khalasi_policy.env.EnvConfig` fields plus ``grid_size``, ``extent``,
``t_limit``), ``sac`` (:class:`~khalasi_policy.sac.SACConfig` fields) and
``train`` (:class:`TrainConfig` fields), optionally ``seed`` and ``family``.

``--config`` takes a path or the name of a shipped config
(``khalasi_policy/configs/<name>.yaml``, e.g. ``khalasi_stage1``).  A shipped
config's ``train.init_from`` may name a checkpoint committed under the
repository's ``docs/training/``: it is read relative to the working directory
first, then to the source checkout the package runs from.  After a plain
``pip install`` (no checkout) the config still loads, and a run that would
start from it stops before anything starts with a one-line error that says to
point ``init_from`` at a checkpoint of your own (or to run the stage before).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import yaml

SHIPPED_CONFIGS = Path(__file__).parent / "configs"
#: The source checkout this package runs from (None after a plain pip install).
SOURCE_CHECKOUT = (Path(__file__).resolve().parents[3]
                   if (Path(__file__).resolve().parents[3] / "docs" / "training").is_dir() else None)
TOP_LEVEL_KEYS = ("name", "flows", "env", "sac", "train")


class ConfigError(ValueError):
    """A training config that cannot be used (the message says why, in one line)."""


@dataclass(frozen=True)
class TrainConfig:
    """The ``train:`` section: how long and how the SAC agent is trained."""

    #: env steps in total (summed over the parallel slots); the run stops there
    total_env_steps: int = 600_000
    #: parallel env slots stepped together (slot i runs flow i % len(flows))
    num_envs: int = 12
    #: env steps acted by the go-to-goal demonstration / random actions before SAC acts
    warmup_steps: int = 12_000
    #: SAC updates after each vector step (of ``num_envs`` env steps)
    updates_per_vector_step: int = 2
    #: env steps between two evaluations of the deterministic policy (best.pt is kept by them)
    eval_every: int = 40_000
    #: evaluation episodes per training flow (seeds 10_000 + i, vertical layout)
    eval_episodes_per_flow: int = 8
    #: env steps between two checkpoints (checkpoint.pt and last.pt)
    checkpoint_every: int = 20_000
    #: stop after this many wall-clock minutes (0 = no limit); a checkpoint is written
    max_wall_minutes: float = 0
    #: torch intra-op threads
    threads: int = 1
    #: env steps between two rows of progress.csv
    log_every: int = 2_000
    #: keep every evaluated policy under snapshots/ (not only the best)
    keep_eval_snapshots: bool = False
    #: another run's checkpoint.pt to start from (networks and optimisers; counters from zero, no warm-up)
    init_from: str | None = None

    @classmethod
    def from_dict(cls, d: dict | None, where: str = "train") -> "TrainConfig":
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"{where}: unknown keys {unknown}; expected some of {sorted(known)}")
        cfg = cls(**d)
        for f in fields(cls):
            v = getattr(cfg, f.name)
            if f.name == "init_from":
                if v is not None and not isinstance(v, str):
                    raise ConfigError(f"{where}.init_from must be a path, got {v!r}")
            elif f.name == "keep_eval_snapshots":
                if not isinstance(v, bool):
                    raise ConfigError(f"{where}.keep_eval_snapshots must be true or false, got {v!r}")
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
                raise ConfigError(f"{where}.{f.name} must be a number >= 0, got {v!r}")
        for name in ("num_envs", "eval_every", "checkpoint_every", "log_every", "threads"):
            if getattr(cfg, name) < 1:
                raise ConfigError(f"{where}.{name} must be >= 1, got {getattr(cfg, name)!r}")
        return cfg

    def as_dict(self) -> dict:
        return asdict(self)


def config_path(spec: str | Path) -> Path:
    """A config file path, or a shipped config's name (``khalasi_stage1``) -> its path."""
    p = Path(spec)
    if p.is_file():
        return p
    shipped = SHIPPED_CONFIGS / f"{spec}.yaml"
    if p.suffix == "" and shipped.is_file():
        return shipped
    names = sorted(q.stem for q in SHIPPED_CONFIGS.glob("*.yaml"))
    raise ConfigError(f"--config {spec}: no such file and not a shipped config (shipped: {', '.join(names)})")


def resolve_init_from(value: str, config_file: Path) -> str:
    """``train.init_from`` as a file that exists: as given, else a shipped config's relative path in the checkout.

    Returns ``value`` unchanged when neither exists (:func:`require_init_from` then says why).
    """
    p = Path(value)
    if p.is_file() or p.is_absolute():
        return value
    shipped = config_file.resolve().parent == SHIPPED_CONFIGS.resolve()
    if shipped and SOURCE_CHECKOUT is not None and (SOURCE_CHECKOUT / p).is_file():
        return str(SOURCE_CHECKOUT / p)
    return value


def require_init_from(cfg: dict) -> None:
    """Raise a one-line :class:`ConfigError` when ``train.init_from`` is set but names no file."""
    value = cfg["train"].get("init_from")
    if value is None or Path(value).is_file():
        return
    hint = ("; it is a checkpoint committed in the source repository (docs/training/), which pip does not "
            "install: run the stage before it, or copy the config and point init_from at your own checkpoint.pt"
            if not Path(value).is_absolute() and Path(value).parts[:1] == ("docs",) else "")
    raise ConfigError(f"train.init_from: {value} does not exist{hint}")


def load_config(spec: str | Path) -> dict:
    """Read a training config (a path or a shipped name); the ``train`` section comes back complete and checked."""
    path = config_path(spec)
    try:
        cfg = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"{path}: not a readable YAML file ({e})".replace("\n", " ")) from None
    if not isinstance(cfg, dict):
        raise ConfigError(f"{path}: expected a mapping of {list(TOP_LEVEL_KEYS)}")
    for key in TOP_LEVEL_KEYS:
        if key not in cfg:
            raise ConfigError(f"{path}: missing top-level key {key!r}")
    tc = TrainConfig.from_dict(cfg["train"], where=f"{path}: train")
    if tc.init_from is not None:
        tc = TrainConfig(**{**tc.as_dict(), "init_from": resolve_init_from(tc.init_from, path)})
    cfg["train"] = tc.as_dict()
    return cfg
