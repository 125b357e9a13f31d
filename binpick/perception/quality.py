"""A grasp-quality network in the manner of Dex-Net's GQ-CNN: a depth crop aligned with a candidate grasp in,
the probability that it holds out. Trained on binpick's grasp trials (`binpick trials`, `quality_train.py`).

The crop is metric: CROP_M on a side around the grasp point, turned so that the closing line runs along its
rows, and its depths are relative to the grasp's own depth, so the same grasp reads the same from any camera
height. A second channel marks where the pads go down at the grasp's opening, so the network compares the depths
under the pads with the pads themselves; the opening also enters beside the image. `rerank` scores any
proposer's candidates, drops those the network expects to fail, and orders the rest by the score.
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from binpick.core.errors import BinpickError
from binpick.core.geometry import project, snap, transform
from binpick.description.hand import FRANKA_HAND, HandGeometry
from binpick.perception.graspvdn.checkpoint import load_tensors

CROP_PX = 32
CROP_M = 0.16  # the hand's footprint (a 0.08 m stroke plus the fingers) with the surroundings it descends into
DEPTH_UNIT_M = 0.05
DEPTH_CLIP = 3.0
WIDTH_UNIT_M = 0.08
CHANNELS = 2  # depth, and the pads' footprint
WEIGHTS = Path(__file__).parent / "weights" / "quality.pt"


class QualityNet(nn.Module):
    def __init__(self, width: int = 16):
        super().__init__()
        w = width
        self.features = nn.Sequential(
            nn.Conv2d(CHANNELS, w, 5, padding=2), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(w, 2 * w, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(2 * w, 4 * w, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
        )  # fmt: skip
        side = CROP_PX // 8
        self.head = nn.Sequential(nn.Linear(4 * w * side * side + 1, 64), nn.ReLU(), nn.Dropout(0.2), nn.Linear(64, 1))
        self.width = width

    def forward(self, crops: torch.Tensor, widths: torch.Tensor) -> torch.Tensor:
        """Logits of success, (N,), for crops (N, CHANNELS, CROP_PX, CROP_PX) and openings (N,) in WIDTH_UNIT_M."""
        f = self.features(crops).flatten(1)
        return self.head(torch.cat([f, widths[:, None]], dim=1))[:, 0]


def fingers(width_m: float, hand: HandGeometry = FRANKA_HAND) -> np.ndarray:
    """(CROP_PX, CROP_PX): 1 under the two pads of a hand opened to width_m, along the crop's rows."""
    xs = (np.arange(CROP_PX) - (CROP_PX - 1) / 2) * (CROP_M / CROP_PX)
    x, y = np.meshgrid(xs, xs)
    half = hand.finger_thick_m / 2
    on = (np.abs(np.abs(x) - (width_m / 2 + half)) <= half) & (np.abs(y) <= hand.finger_width_m / 2)
    return on.astype(np.float64)


def inputs(depth_m: np.ndarray, intr, cam_to_world: np.ndarray, position, opening, width_m: float) -> np.ndarray:
    """The network's image input for one grasp: (CHANNELS, CROP_PX, CROP_PX)."""
    return np.stack([crop(depth_m, intr, cam_to_world, position, opening), fingers(width_m)])


def crop(depth_m: np.ndarray, intr, cam_to_world: np.ndarray, position, opening) -> np.ndarray:
    """The depth crop (CROP_PX, CROP_PX) of one grasp, float64, on the SNAP grid."""
    cam_from_world = np.linalg.inv(cam_to_world)
    m = transform(cam_from_world, np.asarray(position, float))
    o = transform(cam_from_world, np.asarray(position, float) + 0.02 * np.asarray(opening, float))
    uv, uv_o = project(m, intr), project(o, intr)
    angle = float(np.arctan2(uv_o[1] - uv[1], uv_o[0] - uv[0]))
    scale = (CROP_PX / CROP_M) / (intr.fx / max(float(m[2]), 1e-3))
    c, s = np.cos(-angle) * scale, np.sin(-angle) * scale
    centre = (CROP_PX - 1) / 2
    # Image point x goes to scale * R(-angle) (x - uv) + centre: the closing line along the crop's rows.
    A = np.array([[c, -s, centre - c * uv[0] + s * uv[1]], [s, c, centre - s * uv[0] - c * uv[1]]])
    rel = (np.nan_to_num(depth_m.astype(np.float64), nan=0.0) - float(m[2])) / DEPTH_UNIT_M
    out = cv2.warpAffine(rel, A, (CROP_PX, CROP_PX), flags=cv2.INTER_NEAREST, borderValue=DEPTH_CLIP)
    return snap(np.clip(out, -DEPTH_CLIP, DEPTH_CLIP))


def load_net(path: Path) -> QualityNet:
    path = Path(path)
    if not path.is_file():
        raise BinpickError(f"no grasp-quality weights at {path}; train them with binpick train-quality")
    try:
        ck = load_tensors(path)
        net = QualityNet(int(ck["width"]))
        net.load_state_dict({k: v.float() for k, v in ck["state_dict"].items()})
    except Exception as exc:  # noqa: BLE001  (any unreadable file: one line that says which)
        why = type(exc).__name__
        raise BinpickError(f"cannot read grasp-quality weights {path} ({why}); retrain or restore them") from None
    net.meta = {k: ck[k] for k in ("threshold", "val_auc", "val_accuracy") if k in ck}
    return net.eval()


class QualityScorer:
    """The network in float64, its probabilities snapped: the same scores on every CPU (see GraspVDN's maps)."""

    def __init__(self, path: Path = WEIGHTS):
        self.net = load_net(path).double()

    def __call__(self, frame, grasps) -> np.ndarray:
        if not grasps:
            return np.zeros(0)
        f = frame
        x = np.stack([inputs(f.depth_m, f.intrinsics, f.cam_to_world, g.position, g.rotation[:, 1], g.width_m)
                      for g in grasps])  # fmt: skip
        widths = np.array([g.width_m / WIDTH_UNIT_M for g in grasps], float)
        with torch.no_grad():
            logits = self.net(torch.from_numpy(x), torch.from_numpy(widths))
        return snap(torch.sigmoid(logits).numpy())


@lru_cache(maxsize=4)
def scorer(path: str | None = None) -> QualityScorer:
    return QualityScorer(Path(path) if path else WEIGHTS)


def rerank(frame, grasps: list, min_quality: float, path: str | None = None) -> list:
    """Each grasp scored by the network (its earlier score kept in info), those below min_quality dropped."""
    q = scorer(path)(frame, grasps)
    return [replace(g, score=float(p), info={**g.info, "proposer_score": g.score, "quality": float(p)})
            for g, p in zip(grasps, q) if p >= min_quality]  # fmt: skip
