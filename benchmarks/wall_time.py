"""End to end: a recorded `binpick run` of this tree beside the same command at a baseline commit, in one run.

Each run is a whole process, timed from launch to exit (imports, the pile's settling, the episode, the
report and the recording), so the figure is the one a user waits for. The baseline is checked out into a
temporary git worktree and runs with this tree's virtual environment. The two alternate, seed by seed, so
that a machine that slows down mid-run slows both.

    .venv/bin/python -m benchmarks.wall_time [--seeds 300] [--baseline 482dc72] [--objects 30]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(tree: Path, seed: int, objects: int, out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "binpick.cli", "run", "--objects", str(objects), "--seed", str(seed)]
    t0 = time.perf_counter()
    subprocess.run([*cmd, "--out", str(out)], cwd=tree, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    report = json.loads((out / "report.json").read_text())
    return {
        "wall_s": wall,
        "cell_s": report["sim_time_s"],
        "success": f"{report['successes']}/{report['attempts']}",
        "clearance": report["clearance"],
        "mpph": report["mpph"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[300])
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--baseline", default="482dc72", help="git commit to compare with")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="binpick_wall_") as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=ROOT, check=True)
        try:
            rows = []
            for seed in args.seeds:
                for label, tree in (("baseline", base), ("this tree", ROOT)):
                    r = run(tree, seed, args.objects, Path(tmp) / f"{label.replace(' ', '_')}_{seed}")
                    rows.append({"tree": label, "seed": seed, **r})
                    print(
                        f"{label:<10} seed {seed}: {r['wall_s']:6.1f} s wall, {r['cell_s']:6.1f} s cell "
                        f"({r['cell_s'] / r['wall_s']:.2f}x real time), {r['success']} picks, "
                        f"clearance {r['clearance']:.3f}, MPPH {r['mpph']:.0f}",
                        flush=True,
                    )
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    total = {t: [r for r in rows if r["tree"] == t] for t in ("baseline", "this tree")}
    wall = {t: sum(r["wall_s"] for r in rs) for t, rs in total.items()}
    rate = {t: sum(r["cell_s"] for r in rs) / wall[t] for t, rs in total.items()}
    print(
        f"over {len(args.seeds)} seed(s): wall {wall['baseline']:.1f} s -> {wall['this tree']:.1f} s "
        f"({wall['baseline'] / wall['this tree']:.2f}x faster); real-time factor {rate['baseline']:.2f}x -> "
        f"{rate['this tree']:.2f}x ({rate['this tree'] / rate['baseline']:.2f}x)"
    )


if __name__ == "__main__":
    main()
