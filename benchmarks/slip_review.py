"""Why picks slip: run default episodes and, for every pick lost during the lift or the transfer, judge
the grasp from the simulator's state at the moment the fingers closed (ground truth, for judging only),
beside the same measures for the picks that were delivered.

    python benchmarks/slip_review.py --seeds 300:305 --proposer graspvdn

Causes, first that holds:
- under a neighbour: another object rested on the grasped one when the fingers closed;
- on a thin edge: the fingers closed to under THIN_M;
- off the centre of mass: the pads' midpoint was more than OFF_COM_M from the centre of mass, in plan
  (the object turns about the closing line: the pads' torsional friction is small);
- centred: none of these.
"""

from __future__ import annotations

import argparse
import collections
import json

import numpy as np

from binpick.cell.episode import Cell
from binpick.cell.executor import Executor
from binpick.config import load_config
from binpick.runner import make_proposer_from

OFF_COM_M = 0.015
THIN_M = 0.006


def snapshot(wc) -> dict | None:
    held = wc.held_object()
    if held is None:
        return None
    c = wc.world.client
    com = np.asarray(c.getBasePositionAndOrientation(held.body)[0])
    top = c.getAABB(held.body)[1][2]
    pads = [np.asarray(cp[5]) for cp in c.getContactPoints(bodyA=wc.robot.body, bodyB=held.body)]
    mid = np.mean(pads, axis=0) if pads else com
    ids = {o.body for o in wc.objects}
    on_top = any(
        cp[2] in ids and cp[2] != held.body and cp[7][2] < -0.7 and cp[9] > 0.05
        for cp in c.getContactPoints(bodyA=held.body)
    )
    return dict(
        object=held.name,
        on_top=on_top,
        depth_m=float(top - mid[2]),
        off_com_m=float(np.linalg.norm((mid - com)[:2])),
        width_m=wc.robot.gripper_width(),
    )


def cause(s: dict) -> str:
    if s["on_top"]:
        return "under a neighbour"
    if s["width_m"] < THIN_M:
        return "on a thin edge"
    if s["off_com_m"] > OFF_COM_M:
        return "off the centre of mass"
    return "centred"


def review_seed(seed: int, proposer: str, overrides=()) -> list[dict]:
    """Every executed pick of one default episode that held its object when the fingers closed, with the
    grasp's judged cause (the cause matters for the slipped ones; the rest are the comparison)."""
    cfg = load_config(None, [f"seed={seed}", f"perception.proposer={proposer}", *overrides])
    cell = Cell(cfg, make_proposer_from(cfg))
    snaps: dict[int, dict | None] = {}  # by the index of the pick being made; the last close wins
    grip = Executor.grip

    def watched_grip(self, width_m, *a, **k):
        out = grip(self, width_m, *a, **k)
        if width_m == 0.0:
            snaps[len(cell.metrics.events)] = snapshot(cell.wc)
        return out

    Executor.grip = watched_grip
    try:
        stop = cell.run()
        m = cell.metrics
        summary = dict(seed=seed, stop=stop, successes=m.successes, attempts=m.attempts, objects=m.objects)
        summary.update(delivered=cell.accounting()["destination"], mpph=round(m.mpph, 1))
        print("episode", json.dumps(summary), flush=True)
    finally:
        Executor.grip = grip
        cell.close()
    rows = []
    for i, ev in enumerate(cell.metrics.events):
        s = snaps.get(i)
        if ev.executed and s is not None:
            rows.append(
                dict(
                    seed=seed,
                    pick=ev.index,
                    outcome=ev.outcome,
                    reason=ev.reason,
                    detail=ev.detail,
                    cause=cause(s),
                    **s,
                )
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="300:305", help="A:B, seeds A to B-1")
    ap.add_argument("--proposer", default="graspvdn")
    ap.add_argument("--set", action="append", default=[], help="a config override KEY=V, as in binpick run")
    ap.add_argument("--json", default=None, help="write every judged pick here")
    args = ap.parse_args()
    a, b = (int(x) for x in args.seeds.split(":"))
    found = []
    for seed in range(a, b):
        for row in review_seed(seed, args.proposer, args.set):
            found.append(row)
            if row["reason"] == "slipped":
                print(json.dumps(row), flush=True)
    slipped = [f for f in found if f["reason"] == "slipped"]
    held = [f for f in found if f["outcome"] == "success"]
    tally = collections.Counter(f["cause"] for f in slipped)
    print(f"{len(slipped)} slipped picks:", dict(tally.most_common()))
    for name, rows in (("slipped", slipped), ("delivered", held)):
        off = np.array([r["off_com_m"] for r in rows])
        if len(off):
            print(
                f"{name}: {len(rows)} picks, off the centre of mass median {np.median(off) * 100:.1f} cm, "
                f"over {OFF_COM_M * 100:.1f} cm {np.mean(off > OFF_COM_M):.0%}"
            )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(found, f, indent=1)


if __name__ == "__main__":
    main()
