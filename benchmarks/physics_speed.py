"""Physics speed: `--objects 30` with binpick's physics settings beside other settings, in one run.

All runs use the same scene seed, cell and proposer. "pybullet_defaults" differs only in the physics settings
pybullet ships with (no sleeping, collision hulls built from every mesh vertex); "iterations_150" runs the fine
solver count throughout (as before issue 34), "iterations_50" the coarse one throughout (as before the
holding-grasps issue); "hand_before" is that issue's whole old hand (50
iterations, position-controlled fingers, the stock finger hulls). The picks differ once the physics does, so
the comparable figure is simulated seconds per wall second.

    .venv/bin/python -m benchmarks.physics_speed [--objects 30] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

from binpick.config import load_config
from binpick.experiments.runner import run_episode

BASELINE = ["physics.sleeping=false", "physics.hull_vertices_only=false"]
VARIANTS = {
    "binpick": [],
    "iterations_150": ["physics.free_solver_iterations=null"],
    "iterations_50": ["physics.solver_iterations=50"],
    "hand_before": [
        "physics.solver_iterations=50",
        "robot.gripper.grasp=position",
        "robot.urdf=robots/franka_panda/panda_stock_pads.urdf",
    ],
    "pybullet_defaults": BASELINE,
}


def measure(label: str, overrides: list[str], objects: int, seed: int, out: str) -> dict:
    cfg = load_config(overrides=[f"scene.objects={objects}", f"seed={seed}", *overrides])
    t0 = time.perf_counter()
    report = run_episode(cfg, f"{out}/{label}", record=False)
    wall = time.perf_counter() - t0
    return dict(
        label=label,
        wall_s=wall,
        sim_s=report["sim_time_s"],
        sim_per_wall=report["sim_time_s"] / wall,
        mpph=report["mpph"],
        ideal_mpph=report["ideal_mpph"],
        success_rate=report["success_rate"],
        attempts=report["attempts"],
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="logs/bench_physics")
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    args = ap.parse_args()
    names = ["binpick", *[v for v in args.variants if v != "binpick"]]
    rows = [measure(name, VARIANTS[name], args.objects, args.seed, args.out) for name in names]
    head = ("wall s", "sim s", "sim/wall", "MPPH", "ideal", "success", "attempts")
    print(f"{'physics':<18} " + " ".join(f"{h:>8}" for h in head))
    for r in rows:
        print(
            f"{r['label']:<18} {r['wall_s']:8.1f} {r['sim_s']:8.1f} {r['sim_per_wall']:9.2f} {r['mpph']:7.0f} "
            f"{r['ideal_mpph']:7.0f} {r['success_rate']:8.2f} {r['attempts']:8d}"
        )
    for r in rows[1:]:
        ratio = rows[0]["sim_per_wall"] / r["sim_per_wall"]
        print(f"binpick against {r['label']} (sim seconds per wall second): {ratio:.2f}x")


if __name__ == "__main__":
    main()
