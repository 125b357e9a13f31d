"""Stand-in episode tasks for the sweep tests: fast, and able to crash their worker on purpose."""

import os
import signal

from binpick.observe.metrics import PHASES, REASONS


def fake_episode(payload: dict) -> dict:
    seed = int(next(o for o in payload["overrides"] if o.startswith("seed=")).split("=")[1])
    if "crash" in payload["out"] and seed == 1:
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would
    if "raise" in payload["out"] and seed == 1:
        raise RuntimeError("episode blew up")
    os.makedirs(payload["out"], exist_ok=True)
    with open(os.path.join(os.path.dirname(payload["out"]), "..", "calls.log"), "a") as f:
        f.write(f"{payload['out']}\n")
    return dict(
        objects=5, attempts=4, successes=3, success_rate=0.75, clearance=0.6, delivered=3, mpph=600.0 + seed,
        ideal_mpph=900.0, sim_time_s=18.0, wall_time_s=1.0, failures={r: 0 for r in REASONS},
        cycle_breakdown_s={p: 1.0 for p in PHASES}, stop_reason="source_empty", executed=4, executed_successes=3,
    )  # fmt: skip


def slow_episode(payload: dict) -> dict:
    """Seeds 0 and 1 finish at once; the rest run until stopped (for SIGTERM to a sweep)."""
    import time

    seed = int(next(o for o in payload["overrides"] if o.startswith("seed=")).split("=")[1])
    if seed >= 2:
        time.sleep(120)
    return fake_episode(payload)
