"""Sweeps and datasets on a Ray cluster (`--ray local|auto|ADDRESS`): each task one worker's payload, its outcome
reported as the worker processes report theirs (core/parallel.py)."""

from __future__ import annotations

import importlib

from binpick.core.errors import BinpickError, one_line


def run_tasks(address: str, tasks, on_outcome, task: str) -> None:
    """The same episodes as Ray tasks: `local` starts a Ray instance here, `auto` or an address joins a
    running cluster (every node needs binpick installed and the sweep directory on a shared path)."""
    import ray

    from binpick.core.parallel import Outcome, resolve

    connect(address)
    remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    fn = resolve(task)
    if not fn.__module__.startswith("binpick."):
        # A task from outside the package (a user's, or a test's) travels by value: the nodes have binpick,
        # not necessarily the module it came from.
        from ray import cloudpickle

        cloudpickle.register_pickle_by_value(importlib.import_module(fn.__module__))
    refs = {remote.remote(fn, payload): key for key, payload in tasks}
    try:
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                key = refs.pop(ref)
                try:
                    on_outcome(Outcome(key, True, ray.get(ref)))
                except ray.exceptions.RayError as exc:
                    on_outcome(Outcome(key, False, error=_ray_error(exc)))
    finally:
        for ref in refs:
            ray.cancel(ref, force=True)
        if address == "local":
            ray.shutdown()


def connect(address: str) -> None:
    import logging
    import os

    os.environ.setdefault("RAY_BACKEND_LOG_LEVEL", "error")
    try:
        import ray
    except ImportError:
        raise BinpickError("--ray needs Ray: pip install 'binpick[ray]'") from None
    if ray.is_initialized():
        return
    from binpick.core.quiet import quiet_stdout

    try:
        with quiet_stdout():  # Ray's C++ core logs every retry of a failing connection on stderr
            ray.init(
                address=None if address == "local" else address,
                include_dashboard=False,
                log_to_driver=False,
                logging_level=logging.ERROR,
            )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise BinpickError(f"cannot reach a Ray cluster at '{address}': {one_line(exc)}") from None


def _ray_task(fn, payload: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    return fn(payload)


def _ray_error(exc) -> str:
    cause = getattr(exc, "cause", None)
    return one_line(cause if cause is not None else exc)
