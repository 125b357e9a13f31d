"""Images -> network input: normalise RGB and depth, warp by an affine (resize, and T in training)."""

from __future__ import annotations

import cv2
import numpy as np

DEPTH_SCALE_M = 0.1  # depth is relative to the image's median, in 10 cm units: invariant to camera height


def normalise(rgb: np.ndarray | None, depth_m: np.ndarray | None, modality: str) -> np.ndarray:
    """(H, W, C) float32 channels for a modality: rgb, depth or rgbd."""
    chans = []
    if modality in ("rgb", "rgbd"):
        chans.append((rgb.astype(np.float32) / 255.0 - 0.5) / 0.25)
    if modality in ("depth", "rgbd"):
        d = depth_m.astype(np.float32)
        ok = np.isfinite(d)
        med = float(np.median(d[ok])) if ok.any() else 0.0
        rel = np.clip(np.where(ok, (d - med) / DEPTH_SCALE_M, 0.0), -4, 4)
        chans.append(rel[..., None])
    return np.concatenate(chans, axis=-1)


def warp(x: np.ndarray, affine: np.ndarray, out_hw: tuple[int, int]) -> np.ndarray:
    """Warp (H, W, C) by a 2x3 affine into (C, h, w); outside the image is zero (the mean)."""
    y = cv2.warpAffine(x, affine, (out_hw[1], out_hw[0]), flags=cv2.INTER_LINEAR, borderValue=0)
    if y.ndim == 2:
        y = y[..., None]
    return np.ascontiguousarray(y.transpose(2, 0, 1))
