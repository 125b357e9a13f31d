"""Wall time of the same sweep on 1 worker and on N workers, in one invocation.

    .venv/bin/python -m benchmarks.sweep_scaling --objects 10 --seeds 0:6 --workers 2

Each run starts from an empty directory, so nothing is skipped, and runs the very same episodes (same
seeds and config; the budget clock makes every pick identical). Prints both times and the speed-up.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from binpick.experiments.sweep import SweepSpec, load_rows, parse_seeds, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--seeds", default="0:6")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--record", action="store_true", help="also write rerun recordings")
    args = ap.parse_args()
    spec = SweepSpec(objects=args.objects, seeds=parse_seeds(args.seeds), record=args.record)
    times, picks = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, args.workers):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            counts = run_sweep(spec, out, workers)
            times[workers] = time.perf_counter() - t0
            rows = load_rows(out)
            picks[workers] = {k: (r.get("successes"), r.get("mpph")) for k, r in rows.items()}
            print(f"{workers} worker(s): {len(rows)} episodes ({counts}) in {times[workers]:.1f} s", flush=True)
    same = picks[1] == picks[args.workers]
    speedup = times[1] / times[args.workers]
    print(f"speed-up with {args.workers} workers: {speedup:.2f}x; same picks and MPPH: {same}")
    print(json.dumps({"seconds": times, "speedup": speedup, "identical_results": same}))


if __name__ == "__main__":
    main()
