"""Run independent tasks over worker processes, one simulator per process, surviving worker crashes.

Each worker is a spawned process that imports the task function once and runs one task at a time, so
pybullet clients and torch models never share a process. The parent hands each task to an idle worker and
knows which task every worker holds: when a worker dies (a segfault, the OOM killer, `kill -9`), only
that task is lost, reported as an error with the exit code, and a fresh worker takes its place.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import queue
import signal
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from binpick.core.errors import one_line


@dataclass
class Outcome:
    key: str
    ok: bool
    value: Any = None  # the task function's return value when ok
    error: str | None = None  # one line when not ok


def resolve(path: str) -> Callable:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def _worker(fn_path: str, tasks, results, threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what Ctrl-C means
    os.environ["OMP_NUM_THREADS"] = str(threads)
    try:
        import torch

        torch.set_num_threads(threads)
    except ImportError:
        pass
    fn = resolve(fn_path)
    while True:
        item = tasks.get()
        if item is None:
            return
        key, payload = item
        try:
            results.put((key, True, fn(payload), None))
        except BaseException as exc:  # noqa: BLE001  (any failure of one task is that task's error)
            results.put((key, False, None, one_line(exc)))


class _Slot:
    def __init__(self, ctx, fn_path: str, results, threads: int):
        self.tasks = ctx.Queue()
        self.process = ctx.Process(target=_worker, args=(fn_path, self.tasks, results, threads), daemon=True)
        self.process.start()
        self.key: str | None = None


def run_tasks(
    fn_path: str,
    tasks: Iterable[tuple[str, Any]],
    workers: int,
    on_outcome: Callable[[Outcome], None] | None = None,
    threads_per_worker: int = 1,
) -> list[Outcome]:
    """Run `fn(payload)` for every (key, payload) over `workers` processes; `fn_path` is "module:function".

    Outcomes arrive through `on_outcome` as tasks finish, in completion order, and are also returned.
    Ctrl-C stops the workers at once; what finished before has already been handed to `on_outcome`.
    """
    pending = list(tasks)
    pending.reverse()
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    slots = [_Slot(ctx, fn_path, results, threads_per_worker) for _ in range(max(1, min(workers, len(pending))))]
    outcomes: list[Outcome] = []

    def finish(o: Outcome) -> None:
        outcomes.append(o)
        if on_outcome is not None:
            on_outcome(o)

    try:
        while True:
            for slot in slots:
                if slot.key is None and pending:
                    slot.key, payload = pending.pop()
                    slot.tasks.put((slot.key, payload))
            busy = [s for s in slots if s.key is not None]
            if not busy:
                break
            try:
                key, ok, value, error = results.get(timeout=0.2)
            except queue.Empty:
                key = None
            if key is not None:
                owner = next((s for s in slots if s.key == key), None)
                if owner is not None:  # else its worker was already reported dead
                    owner.key = None
                    finish(Outcome(key, ok, value, error))
            for i, slot in enumerate(slots):
                if slot.key is not None and not slot.process.is_alive():
                    code = slot.process.exitcode
                    finish(Outcome(slot.key, False, error=f"worker process died (exit code {code})"))
                    slots[i] = _Slot(ctx, fn_path, results, threads_per_worker)
    finally:
        _stop(slots)
    return outcomes


def _stop(slots: list[_Slot], grace_s: float = 8.0) -> None:
    """Every worker leaves: idle ones at once; busy ones get SIGTERM, save their episode's report, then
    leave; any still there after the grace period are killed, so none outlives the parent."""
    for slot in slots:
        if slot.process.is_alive():
            slot.tasks.put(None)
            if slot.key is not None:
                slot.process.terminate()
    deadline = time.monotonic() + grace_s
    for slot in slots:
        slot.process.join(timeout=max(0.0, deadline - time.monotonic()))
    for slot in slots:
        if slot.process.is_alive():
            slot.process.kill()
            slot.process.join(timeout=5)
