"""Where a step's wall time goes: one episode in this process, every physics step timed and filed by the cycle's
phase, the reflex's threshold phase (free space or contact) and whether any part is awake.

    .venv/bin/python -m benchmarks.diagnostics.step_profile [--seed 400] [--objects 30] [--set KEY=VALUE ...]

"Awake" is sampled every 8th step: a part (not the arm, not a tote) moving faster than the world's rest check
allows. The table's rows are (phase, reflex phase, awake); it prints steps, wall seconds and ms per step. Tune on
seeds 400-419; the report seeds are 300-304.
"""

from __future__ import annotations

import argparse
import collections
import time

from binpick.cell import clock as clock_mod
from binpick.cell import reflex as reflex_mod
from binpick.config import load_config
from binpick.experiments.runner import run_episode
from binpick.sim import world as world_mod

SAMPLE = 8


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=400)
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--object-set", default="random_test")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default="logs/step_profile")
    args = ap.parse_args()
    cfg = load_config(None, [f"seed={args.seed}", f"scene.objects={args.objects}",
                             f"scene.object_set={args.object_set}", *args.set])  # fmt: skip
    table: dict[tuple, list[float]] = collections.defaultdict(lambda: [0, 0.0])
    state = {"awake": False, "n": 0}
    original = clock_mod.Clock.step
    monitors = []
    init = reflex_mod.Monitor.__init__

    def remember(self, *a, **k):
        init(self, *a, **k)
        monitors.append(self)

    reflex_mod.Monitor.__init__ = remember

    def step(self, n: int = 1) -> None:
        w = self.world
        monitor = monitors[-1] if monitors else None
        for _ in range(n):
            state["n"] += 1
            if state["n"] % SAMPLE == 0:
                state["awake"] = _awake(w)
            t0 = time.perf_counter()
            original(self, 1)
            key = (self.current or "-", monitor.phase if monitor is not None and monitor.active else "-",
                   state["awake"])  # fmt: skip
            table[key][0] += 1
            table[key][1] += time.perf_counter() - t0

    clock_mod.Clock.step = step
    t0 = time.perf_counter()
    report = run_episode(cfg, f"{args.out}/seed_{args.seed}", record=False)
    wall = time.perf_counter() - t0
    clock_mod.Clock.step = original
    steps = sum(v[0] for v in table.values())
    stepped = sum(v[1] for v in table.values())
    print(f"seed {args.seed}: {report['sim_time_s']:.1f} s of cell time in {wall:.1f} s of wall time "
          f"({report['sim_time_s'] / wall:.2f}x real time); {steps} steps, {stepped:.1f} s in them; "
          f"success {report['successes']}/{report['attempts']}, timing {report.get('timing')}")  # fmt: skip
    print(f"{'phase':<12} {'reflex':<8} {'awake':<6} {'steps':>7} {'wall s':>7} {'ms/step':>8} {'share':>6}")
    for key, (n, s) in sorted(table.items(), key=lambda kv: -kv[1][1]):
        print(f"{key[0]:<12} {key[1]:<8} {str(key[2]):<6} {n:>7} {s:>7.2f} {1000 * s / n:>8.3f} {s / stepped:>6.1%}")
    return 0


def _awake(w) -> bool:
    c = w.client
    for body in range(c.getNumBodies()):
        uid = c.getBodyUniqueId(body)
        if uid in w._rest:
            (vx, vy, vz), (ax, ay, az) = c.getBaseVelocity(uid)
            if vx * vx + vy * vy + vz * vz > world_mod.REST_SPEED_MPS**2 or ax * ax + ay * ay + az * az > \
                    world_mod.REST_SPIN_RADPS**2:  # fmt: skip
                return True
    return False


if __name__ == "__main__":
    raise SystemExit(main())
