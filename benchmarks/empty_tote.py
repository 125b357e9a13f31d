"""How often the cell misreads the source tote: parts seen in the empty tote (the cell then looks, and climbs the
recovery ladder, until it is stuck), and an empty tote seen where one part is left (it stops too early). Each
empty-tote check (`episode.empty_check`) on the same sensor frames from the observation pose.

    .venv/bin/python -m benchmarks.empty_tote --seeds 400:420 [--frames 10] [--object-sets random_train random_test]

For each seed and object set, one part is dropped into the tote as a pile's parts are (it lands anywhere, at the
walls and in the corners too): frames with it there, then frames with it taken out (the empty tote).
"""

from __future__ import annotations

import argparse
from collections import Counter

import cv2
import numpy as np

from binpick.cell.referee import Referee
from binpick.cell.sensing import commissioned_heights, perception_request
from binpick.cell.workcell import Workcell
from binpick.config import load_config
from binpick.experiments.sweep import parse_seeds
from binpick.perception import pile
from binpick.perception.heightmap import MIN_OBJECT_M

CHECKS = ("floor, any cell (before issue 38)", "floor, patches", "reference, patches (episode.empty_check)")


def reads(wc: Workcell, frames: int, reference: np.ndarray) -> tuple[Counter, list[int]]:
    """Frames each check reads as empty, and the largest patch (8-connected cells) standing above the reference
    in each frame."""
    empty, patches = Counter(), []
    for k in range(frames):
        req = perception_request(wc, wc.render(rng=wc.camera_rng, time_s=k * 0.1), 1)
        h, lo = pile.heights(req)
        floor = float(lo[2])
        empty[CHECKS[0]] += pile.empty(h, floor)
        empty[CHECKS[1]] += pile.empty(h, floor, None, pile.EMPTY_MIN_CELLS)
        empty[CHECKS[2]] += pile.empty(h, floor, reference, pile.EMPTY_MIN_CELLS)
        proud = (h >= np.maximum(reference, floor) + MIN_OBJECT_M).astype(np.uint8)
        _, _, stats, _ = cv2.connectedComponentsWithStats(proud, connectivity=8)
        patches.append(int(stats[1:, cv2.CC_STAT_AREA].max(initial=0)))
    return empty, patches


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="400:420")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--object-sets", nargs="+", default=["random_train", "random_test"])
    args = ap.parse_args()
    n = 0
    with_part, without = Counter(), Counter()
    smallest, largest_noise = [], 0
    for object_set in args.object_sets:
        for seed in parse_seeds(args.seeds):
            cfg = load_config(overrides=["scene.objects=1", f"scene.object_set={object_set}"])
            cfg.seed = seed
            wc = Workcell(cfg, commission=True)
            try:
                reference = commissioned_heights(wc)
                wc.reset_arm(wc.q_observe)
                parts = Referee(wc).in_source()
                if not parts:
                    continue
                seen, patches = reads(wc, args.frames, reference)
                with_part.update(seen)
                smallest.append((min(patches), parts[0].name))
                for i, o in enumerate(wc.objects):
                    wc.world.client.resetBasePositionAndOrientation(o.body, [5.0 + i, 5.0, 0.1], [0, 0, 0, 1])
                seen, noise = reads(wc, args.frames, reference)
                without.update(seen)
                largest_noise = max(largest_noise, max(noise))
                n += 1
            finally:
                wc.close()
    frames = n * args.frames
    print(f"seeds {args.seeds}, object sets {args.object_sets}: {n} scenes of one part, {args.frames} frames each\n")
    print("| empty check | empty tote read as holding parts | one part left read as empty |")
    print("|---|---|---|")
    for c in CHECKS:
        print(f"| {c} | {frames - without[c]} of {frames} ({1 - without[c] / frames:.3f}) | "
              f"{with_part[c]} of {frames} ({with_part[c] / frames:.3f}) |")  # fmt: skip
    smallest.sort()
    print(f"\nlargest patch above the reference in a frame of the empty tote: {largest_noise} cells")
    print(f"smallest a lone part made (least over its frames): {smallest[:5]}; a part from {pile.EMPTY_MIN_CELLS}")


if __name__ == "__main__":
    main()
