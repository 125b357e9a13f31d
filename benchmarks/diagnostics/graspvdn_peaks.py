"""Where GraspVDN's heatmap peaks land on held-out scenes, and why images miss the accuracy bar (E < 0.1):
per peak threshold, the peaks on labelled parts, second peaks on one part, peaks on parts the labeller marked
nothing on and on the tote; and the images that miss A, by cause.

    .venv/bin/python -m benchmarks.diagnostics.graspvdn_peaks --data data/test_cell23 [--checkpoint FILE] \
        [--thresholds 0.3 0.5]
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from binpick.learn.graspvdn_train import SceneImages, TrainConfig, _batch
from binpick.learn.scenes import load_scenes
from binpick.perception.graspvdn import decode
from binpick.perception.graspvdn.labels import apply_points, compose, input_to_map, invert, resize_matrix
from binpick.perception.graspvdn.proposer import load_model, shipped_checkpoint


def _landing(data: SceneImages, i: int, pred: np.ndarray, to_image: np.ndarray) -> list[str]:
    mask = data.masks[i]
    h, w = mask.shape
    labelled = {g.body for g in data.labels[i]}
    objects = {int(c[0]) for c in data.context[i]}
    seen: Counter = Counter()
    out = []
    for u, v in np.round(apply_points(to_image, pred)).astype(int).reshape(-1, 2) if len(pred) else []:
        body = int(mask[min(max(v, 0), h - 1), min(max(u, 0), w - 1)])
        kind = "labelled part" if body in labelled else "part with no labels" if body in objects else "tote or floor"
        if kind == "labelled part" and seen[body]:
            kind = "second peak on a part"
        seen[body] += 1
        out.append(kind)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--thresholds", type=float, nargs="+", default=[0.3, 0.5])
    args = ap.parse_args()
    model = load_model(args.checkpoint or shipped_checkpoint("rgbd")).eval()
    cfg = TrainConfig(**model.meta.get("train_config", {"model": model.cfg.model_dump()}))
    data = SceneImages(load_scenes(args.data), model.cfg.modality, truth=True)
    to_image = invert(compose(input_to_map(cfg.model.shrink), resize_matrix(data.image_hw, cfg.model.input_hw)))
    maps = []
    for start in range(0, len(data), cfg.batch_size):
        idx = range(start, min(start + cfg.batch_size, len(data)))
        x, _, _, centres = _batch(data, idx, cfg, None)
        with torch.no_grad():
            heat, scalar = model(x)
        maps += [(i, heat[b, 0].numpy(), scalar[b].numpy(), centres[b]) for b, i in enumerate(idx)]
    print("| peak threshold | peaks per image | labelled parts per image | peaks on: | images missing A: |")
    print("|---|---|---|---|---|")
    for t in args.thresholds:
        where, misses, peaks = Counter(), Counter(), 0
        for i, heat, scalar, truth in maps:
            pred = np.array([(p.x, p.y) for p in decode.peaks(heat, scalar, t)]).reshape(-1, 2)
            peaks += len(pred)
            where.update(_landing(data, i, pred, to_image))
            if decode.total_error(truth, pred, cfg.model.output_hw) >= decode.ACCURACY_THRESHOLD:
                cause = (
                    "more peaks than labelled parts"
                    if len(pred) > len(truth)
                    else "no peaks"
                    if not len(pred)
                    else "peaks far from the labels"
                )
                misses[cause] += 1
        fmt = lambda c: ", ".join(f"{k} {v}" for k, v in c.most_common())  # noqa: E731
        labelled = np.mean([len(m[3]) for m in maps])
        print(f"| {t} | {peaks / len(maps):.2f} | {labelled:.2f} | {fmt(where)} | {fmt(misses)} |")


if __name__ == "__main__":
    main()
