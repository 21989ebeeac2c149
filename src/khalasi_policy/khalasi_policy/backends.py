"""Where independent pieces of work run: this process, a local process pool, or Ray.

The evaluation (chunks of episodes), the paper run and the training sweep
hand this module a list of calls ``fn(*args, **kwargs)`` of module-level
functions and get each result back as it completes.  Ray is optional
(``pip install -e '.[ray]'``): :func:`require_ray` turns its absence into a
one-line :class:`BackendError`.

A Ray task runs in a reused worker process, so whatever a function caches at
module level (the evaluation's flows and controllers) is built once per
worker, not once per task.  ``init`` runs once per worker process before its
first task (one torch thread, quiet flow loaders).  The LBM cache is shared
through ``$KHALASI_CACHE``: when the driver has it set, every worker gets the
same value (point it at a shared file system on a cluster; without one, each
node builds its own copy, atomically).  Policy and NetCDF paths must likewise
be readable on every node.

``address``: ``None`` starts a local Ray (``num_cpus`` of it, default all
cores, no dashboard) and shuts it down afterwards; ``"auto"``, ``"HOST:PORT"``
or ``"ray://HOST:PORT"`` joins a running cluster.  When this process is
already connected (``ray.init`` called by the caller, as the tests do), that
session is used and left running.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Any, Callable, Iterable, Iterator

BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = "the ray backend needs Ray, which is not installed: pip install -e '.[ray]'"
# Environment every Ray worker must share with the driver (when the driver sets it).
SHARED_ENV = ("KHALASI_CACHE",)


class BackendError(RuntimeError):
    """A backend cannot be used as asked (Ray missing, a cluster unreachable)."""


def require_ray():
    """The ``ray`` module, or a :class:`BackendError` saying in one line how to install it."""
    try:
        import ray
    except ImportError:
        raise BackendError(RAY_INSTALL_HINT) from None
    return ray


def check_backend(backend: str, address: str | None = None) -> None:
    """Raise :class:`BackendError` for an unknown backend, an address without Ray, or Ray not installed."""
    if backend not in BACKENDS:
        raise BackendError(f"unknown backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise BackendError("--address needs --backend ray")
    if backend == "ray":
        require_ray()


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None):
    """A connected Ray (see module docstring); yields the ``ray`` module."""
    ray = require_ray()
    if ray.is_initialized():
        yield ray
        return
    env = {k: os.environ[k] for k in SHARED_ENV if k in os.environ}
    kwargs: dict[str, Any] = {"log_to_driver": False}
    if env:
        kwargs["runtime_env"] = {"env_vars": env}
    if address is None:
        kwargs.update(num_cpus=num_cpus, include_dashboard=False)
    try:    # "local": a new instance even when RAY_ADDRESS or an earlier `ray start` names another
        ray.init(address=address or "local", **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise BackendError(f"could not start or join Ray at {address or 'a new local instance'}: {first}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


_INITIALISED: set = set()


def _call_in_worker(init: Callable | None, fn: Callable, args: tuple, kwargs: dict):
    """Body of every Ray task: ``init()`` once per worker process, then ``fn(*args, **kwargs)``."""
    if init is not None and init not in _INITIALISED:
        init()
        _INITIALISED.add(init)
    return fn(*args, **kwargs)


def ray_map(fn: Callable, calls: Iterable[tuple[tuple, dict]], *, init: Callable | None = None,
            address: str | None = None, num_cpus: int | None = None,
            cpus_per_task: float = 1) -> Iterator[tuple[int, Any]]:
    """Run ``fn(*args, **kwargs)`` for each ``(args, kwargs)`` as Ray tasks; yield ``(index, result)`` as they finish.

    ``fn`` and ``init`` must be importable module-level functions (Ray ships
    them by reference).  A task's exception is re-raised here.
    """
    calls = list(calls)
    with ray_session(address, num_cpus) as ray:
        task = ray.remote(num_cpus=cpus_per_task)(_call_in_worker)
        pending = {task.remote(init, fn, tuple(a), dict(k)): i for i, (a, k) in enumerate(calls)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                i = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as e:
                    for other in pending:
                        ray.cancel(other)
                    raise e.as_instanceof_cause() from None
                yield i, result
