"""GraspVDN's training targets: vector labels -> heatmap H and scalarmap S (Eq. 3-8), the random
affine T that augments image and labels together (Eq. 5), and the inverse used in decoding (Eq. 14, 16).

A parallel gripper's opening direction is a line, not an arrow: u and -u are the same grasp. The paper's
u' points at one rectangle end o', which a regressor cannot tell from the other. The scalarmap therefore
stores the doubled-angle unit vector (cos 2phi, sin 2phi): still two components with a quadratic sum
of one (Eq. 6-7), but the same for u and -u.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

TOP_LABELS = 20  # Eq. 4: eta = min(n, 20)


@dataclass(frozen=True)
class VectorLabel:
    """{m', u', s} of Eq. 3, in image pixels."""

    u: float
    v: float
    du: float
    dv: float
    score: float
    body: int = -1


def select(labels: list[VectorLabel], top: int = TOP_LABELS) -> list[VectorLabel]:
    """The best label of each object, best objects first, at most `top` (Eq. 4: sparse peaks, one per
    object). Among an object's equally scored labels, the one nearest their centre, so the peak sits
    where the object is most surely graspable rather than at a random one of its ties."""
    by_body: dict[int, list[VectorLabel]] = {}
    for lab in labels:
        by_body.setdefault(lab.body, []).append(lab)
    best = []
    for group in by_body.values():
        s = max(g.score for g in group)
        ties = [g for g in group if g.score >= s - 1e-6]
        cu, cv = np.mean([g.u for g in group]), np.mean([g.v for g in group])
        best.append(min(ties, key=lambda g: (g.u - cu) ** 2 + (g.v - cv) ** 2))
    best.sort(key=lambda g: -g.score)
    return best[:top]


def to_doubled(du: float, dv: float) -> tuple[float, float]:
    phi = np.arctan2(dv, du)
    return float(np.cos(2 * phi)), float(np.sin(2 * phi))


def from_doubled(alpha, beta) -> tuple[np.ndarray, np.ndarray]:
    """Scalarmap components -> a unit opening direction in map pixels (one of its two signs)."""
    phi = 0.5 * np.arctan2(beta, alpha)
    return np.cos(phi), np.sin(phi)


def render_maps(centres: np.ndarray, dirs: np.ndarray, shape: tuple[int, int], sigma: float):
    """H (Eq. 4) and S (Eq. 6-8) from label centres m* (N, 2: x, y in map pixels) and unit directions
    (N, 2), given best first. H takes the max where Gaussians overlap; S is first come, first served."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    heat = np.zeros(shape, np.float32)
    scalar = np.zeros((2, h, w), np.float32)
    taken = np.zeros(shape, bool)
    for (x, y), (dx, dy) in zip(centres, dirs):
        d2 = (xx - x) ** 2 + (yy - y) ** 2
        heat = np.maximum(heat, np.exp(-d2 / (2 * sigma**2)))  # Eq. 4: the max over k
        disk = (d2 <= (2 * sigma + 1) ** 2) & ~taken  # Eq. 6-7 radius; Eq. 8: first come, first served
        a, b = to_doubled(dx, dy)
        scalar[0][disk], scalar[1][disk] = a, b
        taken |= disk
    return heat, scalar


def resize_matrix(src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> np.ndarray:
    """2x3 affine from source to destination pixels, pixel centres at integers."""
    sy, sx = dst_hw[0] / src_hw[0], dst_hw[1] / src_hw[1]
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5]])


def random_affine(rng: np.random.Generator, hw: tuple[int, int], max_rot_rad: float, scale: tuple[float, float]):
    """T of Eq. 5: a random rotation and scale about the image centre (2x3, input pixels)."""
    angle = rng.uniform(-max_rot_rad, max_rot_rad)
    s = rng.uniform(*scale)
    c = ((hw[1] - 1) / 2, (hw[0] - 1) / 2)
    return cv2.getRotationMatrix2D(c, np.degrees(angle), s)


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 2x3 affine that applies b, then a."""
    return (np.vstack([a, [0, 0, 1]]) @ np.vstack([b, [0, 0, 1]]))[:2]


def invert(a: np.ndarray) -> np.ndarray:
    return cv2.invertAffineTransform(a)


def apply_points(a: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return np.asarray(pts, float) @ a[:, :2].T + a[:, 2]


def apply_dirs(a: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    d = np.asarray(dirs, float) @ a[:, :2].T
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)


def input_to_map(shrink: float) -> np.ndarray:
    """Eq. 5's lambda as a pixel-centred affine from network input to output map."""
    return np.array([[shrink, 0, 0.5 * shrink - 0.5], [0, shrink, 0.5 * shrink - 0.5]])


def targets(labels: list[VectorLabel], image_to_input: np.ndarray, shrink: float, map_hw, sigma: float):
    """Maps for one image whose labels are in image pixels and which reaches the network through
    `image_to_input` (resize, and T when augmenting). Returns H, S and the label centres m*."""
    chosen = select(labels)
    to_map = compose(input_to_map(shrink), image_to_input)  # Eq. 5: m* = lambda T(m')
    if not chosen:
        return np.zeros(map_hw, np.float32), np.zeros((2, *map_hw), np.float32), np.zeros((0, 2))
    centres = apply_points(to_map, [(g.u, g.v) for g in chosen])
    dirs = apply_dirs(to_map, [(g.du, g.dv) for g in chosen])
    inside = (centres[:, 0] >= -0.5) & (centres[:, 0] < map_hw[1] - 0.5)
    inside &= (centres[:, 1] >= -0.5) & (centres[:, 1] < map_hw[0] - 0.5)
    heat, scalar = render_maps(centres[inside], dirs[inside], map_hw, sigma)
    return heat, scalar, centres[inside]
