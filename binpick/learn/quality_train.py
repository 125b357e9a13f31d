"""Training the grasp-quality network on grasp trials: crops once, then a few minutes of Adam on 2 cores.

Augmentation keeps the grasp: the crop turned half a turn (the same grasp, fingers swapped) and mirrored across
the closing line. Scenes, not trials, are split, so no pile is both trained and judged on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from scipy import stats
from torch import nn

from binpick.core.errors import BinpickError
from binpick.core.geometry import Intrinsics
from binpick.learn import scene_file
from binpick.perception.quality import WIDTH_UNIT_M, QualityNet, inputs
from binpick.perception.trial_rows import COL

VIEW, SOURCE, X, OX, WIDTH, SUCCESS = (COL[k] for k in ("view", "source", "x", "ox", "width_m", "success"))


def trial_crops(files: list[Path]) -> dict[str, np.ndarray]:
    """Every trial's network input, opening, outcome, source and scene."""
    crops, widths, ys, sources, scenes = [], [], [], [], []
    for k, f in enumerate(files):
        d = scene_file.read(f, ("depth", "cam_to_world", "K", "trials"))
        depth, poses, K, trials = d["depth"], d["cam_to_world"], d["K"], d["trials"]
        h, w = depth.shape[1:]
        intr = Intrinsics(w, h, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
        for row in trials:
            v = int(row[VIEW])
            at, opening = row[X : X + 3], row[OX : OX + 3]
            crops.append(inputs(depth[v].astype(np.float32), intr, poses[v].astype(float), at, opening, row[WIDTH]))
            widths.append(row[WIDTH] / WIDTH_UNIT_M)
            ys.append(row[SUCCESS])
            sources.append(row[SOURCE])
            scenes.append(k)
    if not crops:
        raise BinpickError("no trials in those files")
    return dict(
        crops=np.stack(crops).astype(np.float32), widths=np.asarray(widths, np.float32), y=np.asarray(ys, np.float32),
        source=np.asarray(sources, np.int64), scene=np.asarray(scenes, np.int64),
    )  # fmt: skip


def auc(y: np.ndarray, p: np.ndarray) -> float:
    """Area under the ROC curve: the chance that a success scores above a failure (ties count half)."""
    pos, neg = p[y > 0.5], p[y <= 0.5]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    ranks = stats.rankdata(np.concatenate([pos, neg]))  # tied scores share their average rank
    return float((ranks[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def predict(net: QualityNet, data: dict) -> np.ndarray:
    net.eval()
    with torch.no_grad():
        x = torch.from_numpy(data["crops"])
        return torch.sigmoid(net(x, torch.from_numpy(data["widths"]))).numpy()


def scores(y: np.ndarray, p: np.ndarray, threshold: float = 0.5) -> dict:
    right = (p >= threshold) == (y > 0.5)
    return dict(trials=int(len(y)), success=round(float(y.mean()), 3), accuracy=round(float(right.mean()), 3),
                auc=round(auc(y, p), 3))  # fmt: skip


def _augment(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    turn = torch.rand(len(x), generator=gen) < 0.5
    x = torch.where(turn[:, None, None, None], torch.flip(x, dims=(2, 3)), x)
    mirror = torch.rand(len(x), generator=gen) < 0.5
    return torch.where(mirror[:, None, None, None], torch.flip(x, dims=(2,)), x)


def fit(train: dict, val: dict, epochs: int = 30, lr: float = 1e-3, batch: int = 128, width: int = 16, seed: int = 0,
        log=print) -> tuple[QualityNet, list[dict]]:  # fmt: skip
    """Adam on binary cross-entropy; the epoch with the best validation AUC is kept."""
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    net = QualityNet(width)
    opt = torch.optim.Adam(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    x, w, y = (torch.from_numpy(train[k]) for k in ("crops", "widths", "y"))
    loss_fn = nn.BCEWithLogitsLoss()
    best, best_state, curve = -1.0, None, []
    for epoch in range(epochs):
        net.train()
        order = torch.randperm(len(y), generator=gen)
        total = 0.0
        for i in range(0, len(y), batch):
            idx = order[i : i + batch]
            loss = loss_fn(net(_augment(x[idx], gen), w[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        v = scores(val["y"], predict(net, val))
        curve.append(dict(epoch=epoch + 1, loss=round(total / len(y), 4), **v))
        log(f"epoch {epoch + 1}: loss {total / len(y):.4f}, val accuracy {v['accuracy']:.3f}, AUC {v['auc']:.3f}")
        if v["auc"] > best:
            best, best_state = v["auc"], {k: t.clone() for k, t in net.state_dict().items()}
    net.load_state_dict(best_state)
    return net.eval(), curve


def split_scenes(data: dict, val_frac: float = 0.15) -> tuple[dict, dict]:
    """The last scenes for validation, the rest for training."""
    cut = int(np.ceil(data["scene"].max() * (1 - val_frac)))
    tr = data["scene"] < cut
    return ({k: v[tr] for k, v in data.items()}, {k: v[~tr] for k, v in data.items()})


def export(net: QualityNet, path: Path, meta: dict) -> int:
    """fp16 weights with what they were measured at."""
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.half() for k, v in net.state_dict().items()}
    torch.save({"width": net.width, "state_dict": state, **meta}, path)
    return path.stat().st_size
