"""The analytic baseline: top-down grasps from the wrist depth image alone.

The depth image becomes a gravity-aligned height map of the bin. Candidate centres lie on a coarse grid
over everything above the floor; at each, a set of opening directions is tried. Along each direction the
object's extent at the grasp depth must fit inside the stroke, both finger footprints must be free down to
the fingertips, the palm must clear the pile, and the edges under the pads must be near square to the
closing direction. Survivors are scored by exposure, finger clearance, width margin, side steepness, edge
squareness and whether something higher lies close by.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
import numpy as np

from binpick.core.geometry import project, snap, transform
from binpick.perception.grasp import Grasp, PerceptionRequest, top_down_rotation
from binpick.perception.heightmap import (
    FINGERTIP_ABOVE_FLOOR_M,
    GRID_M,
    box_max,
    floor_flattened,
    grasp_centres,
    height_map,
    heights_at,
    inner_heights,
    tote_bed,
)
from binpick.perception.proposers import ProposerConfig, register_proposer

ANGLES = 16
# The configured hand (req.hand), with 2 mm more margin on the pads and 5 mm on the palm: a height map at
# GRID_M cells blurs edges.
PAD_BLUR_M = 0.002
PALM_BLUR_M = 0.005
OPEN_MARGINS_M = (0.012, 0.02, 0.03, 0.045)  # openings beyond the object's measured extent
MAX_CANDIDATES = 500
NMS_M = 0.02
BURIED_RADIUS_M = 0.05
EDGE_TILT_MAX = 0.7  # tan 35 degrees
PALM_SAMPLES = 22
SIDE_SLOPE_MAX = 0.6  # side tilt (tan) at which the steepness score reaches zero: a friction cone of mu = 0.6


def blurred(hand) -> tuple[float, float, tuple[float, float]]:
    """The configured hand's pad thickness, pad width and palm footprint, each with its height-map margin."""
    return (
        hand.finger_thick_m + PAD_BLUR_M,
        hand.finger_width_m + PAD_BLUR_M,
        tuple(s + PALM_BLUR_M for s in hand.palm_size_m),
    )


def propose_analytic(req: PerceptionRequest) -> list[Grasp]:
    with np.errstate(invalid="ignore"):  # inf - inf where a box leaves the bin: rejected below
        return _propose(req)


class Candidates:
    """Candidate centres x opening directions, with the height profile along each direction."""

    def __init__(self, hmap: np.ndarray, cells: np.ndarray, req: PerceptionRequest):
        self.hmap, self.req = hmap, req
        self.pad_thick, self.pad_width, self.palm_size = blurred(req.hand)
        self.floor, self.wall = float(req.roi_min[2]), float(req.roi_max[2])
        theta = np.arange(ANGLES) * np.pi / ANGLES
        self.dirs = snap(np.stack([np.cos(theta), np.sin(theta)], axis=1))  # (A, 2) in grid (x, y) axes
        perp = np.stack([-self.dirs[:, 1], self.dirs[:, 0]], axis=1)
        self.centers = (cells + 0.5) * GRID_M  # (C, 2) metres from the ROI corner
        shape = (len(cells), ANGLES, 2)
        self.d = np.broadcast_to(self.dirs, shape)
        self.q = np.broadcast_to(perp, shape)
        reach = req.max_width_m / 2 + self.pad_thick + 0.01
        self.s = np.arange(-reach, reach + 1e-9, GRID_M)
        # Three lines under the pads' width: the object must fit between the pads along all of them.
        self.offsets = offsets = np.array([-0.4, 0.0, 0.4]) * self.pad_width
        line = (
            self.centers[:, None, None, None, :]
            + offsets[None, None, :, None, None] * perp[None, :, None, None, :]
            + self.s[None, None, None, :, None] * self.dirs[None, :, None, None, :]
        )
        self.prof = heights_at(hmap, line / GRID_M, self.wall)  # (C, A, L, S)
        self.top = hmap[cells[:, 0].astype(int), cells[:, 1].astype(int)][:, None]  # (C, 1)
        centres = np.broadcast_to(self.centers[:, None, :], shape)
        half = np.full(shape[:2], self.palm_size[1] / 2)
        # The palm every 1 cm along and at five lines across: five samples along 21 cm miss the parts and the
        # walls it meets (the shared checks found a palm blocked on a quarter of these grasps).
        self.palm = self.box(centres, -half, half, self.palm_size[0] / 2, n_s=PALM_SAMPLES, n_t=5)
        self.solid = floor_flattened(hmap, self.floor)  # under the fingertips

    def box(self, centres, s0, s1, half_across, n_s: int = 5, n_t: int = 3, hmap=None):
        hmap = self.hmap if hmap is None else hmap
        return box_max(hmap, self.wall, centres, self.d, self.q, s0, s1, half_across, n_s, n_t)

    def run(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Extent [a, b] of the material above height z that contains the centre, whether it ends, and how
        far the edges tilt away from square to the closing direction under the pads (tan of the angle)."""
        mid = len(self.s) // 2
        occupied = self.prof > z[..., None, None]
        right = np.cumprod(occupied[..., mid:], axis=-1).sum(axis=-1)  # (C, A, L)
        left = np.cumprod(occupied[..., mid::-1], axis=-1).sum(axis=-1)
        closed = np.all((right < len(self.s) - mid) & (left < mid + 1), axis=-1)
        filled = left > 0  # lines whose centre holds material
        a_line, b_line = -(left - 0.5) * GRID_M, (right - 0.5) * GRID_M
        a = np.where(filled, a_line, np.inf).min(axis=-1)
        b = np.where(filled, b_line, -np.inf).max(axis=-1)
        step = self.offsets[1] - self.offsets[0]
        tilt = np.zeros(a.shape)
        for i, j in ((0, 1), (1, 2)):  # neighbouring lines that both hold material
            both = filled[..., i] & filled[..., j]
            spread = np.maximum(np.abs(a_line[..., i] - a_line[..., j]), np.abs(b_line[..., i] - b_line[..., j]))
            tilt = np.maximum(tilt, np.where(both, spread / step, 0.0))
        return a, b, closed & filled[..., 1], tilt

    def lowest(self) -> float:
        """The lowest TCP height: the fingertips FINGERTIP_ABOVE_FLOOR_M above the floor, as GraspVDN's grasps."""
        return self.floor + self.req.hand.finger_below_tcp_m + FINGERTIP_ABOVE_FLOOR_M

    def deep_enough(self, z_grasp: np.ndarray, tip: np.ndarray) -> np.ndarray:
        """The TCP min_depth below the top; or, where the floor sets the grasp's height, the pads over min_depth of
        the part: a part lower than the fingertips' reach below the TCP (a flat one, 1-2 cm) is held by the pads'
        lower band."""
        depth = self.req.hand.min_depth_m
        floored = z_grasp <= self.lowest() + 1e-6
        return (self.top - z_grasp >= depth) | (floored & (self.top - tip >= depth))

    def evaluate(self, z_grasp: np.ndarray) -> dict[str, np.ndarray]:
        """At a grasp height per candidate: the object's extent, the best opening and the finger clearance."""
        # Where the pads meet the part: at the TCP, or within the part where the floor holds the TCP above it.
        z_meet = np.minimum(z_grasp, self.top - self.req.hand.min_depth_m / 2)
        a, b, closed_run, tilt = self.run(z_meet)
        width = b - a
        max_w = self.req.max_width_m
        # Friction cone: the sides the pads squeeze must be steep, or the object pops out of the grasp.
        dz = np.clip(self.top - z_meet - 0.002, 0.002, 0.01)
        a_hi, b_hi, _, _ = self.run(z_meet + dz)
        slope = np.maximum(a_hi - a, b - b_hi) / dz
        fits = closed_run & (width + 0.01 <= max_w) & (width > 0.004)
        fits &= tilt < EDGE_TILT_MAX  # pads press flat on edges square to the closing direction
        centre = self.centers[:, None, :] + ((a + b) / 2)[..., None] * self.dirs[None]  # (C, A, 2)
        tip = z_grasp - self.req.hand.finger_below_tcp_m
        clearance = np.full(width.shape, -np.inf)
        obstacle = np.full(width.shape, np.inf)
        opening = np.minimum(width + OPEN_MARGINS_M[0], max_w)
        for margin in OPEN_MARGINS_M:  # keep the opening whose fingers clear the pile by the most
            o = np.minimum(width + margin, max_w) / 2
            finger = np.maximum(
                self.box(centre, o, o + self.pad_thick, self.pad_width / 2, hmap=self.solid),
                self.box(centre, -o - self.pad_thick, -o, self.pad_width / 2, hmap=self.solid),
            )
            better = tip - finger > clearance
            clearance = np.where(better, tip - finger, clearance)
            obstacle = np.where(better, finger, obstacle)
            opening = np.where(better, 2 * o, opening)
        ok = fits & (clearance > 0.002) & self.deep_enough(z_grasp, tip)
        slope = np.nan_to_num(slope, nan=SIDE_SLOPE_MAX, posinf=SIDE_SLOPE_MAX, neginf=0.0)
        return dict(
            ok=ok,
            z=z_grasp,
            width=width,
            centre=centre,
            opening=opening,
            clearance=clearance,
            obstacle=obstacle,
            slope=slope,
            tilt=tilt,
        )


def _merge(first: dict, second: dict) -> dict:
    use = ~first["ok"] & second["ok"]
    out = {}
    for k, v in first.items():
        mask = use[..., None] if v.ndim == 3 else use
        out[k] = np.where(mask, second[k], v)
    return out


def _propose(req: PerceptionRequest) -> list[Grasp]:
    hmap, seen, origin = height_map(req)
    bed = tote_bed(req, hmap.shape)
    cand_cells = grasp_centres(hmap, seen, float(req.roi_min[2]), MAX_CANDIDATES, bed)
    if len(cand_cells) == 0:
        return []
    c = Candidates(hmap, cand_cells, req)
    below = np.clip(c.prof[:, :, 1].min(axis=-1), c.floor, None)
    depth = np.clip(0.7 * (c.top - below), 0.015, 0.04)
    # As deep as the palm allows (it must stay above everything under the hand), and above the floor.
    z0 = np.maximum(c.top - depth, c.palm - req.hand.palm_above_tcp_m + 0.004)
    below_tcp = req.hand.finger_below_tcp_m
    z0 = np.maximum(z0, c.lowest())
    result = c.evaluate(z0)
    # In dense clutter the fingertips may land on a neighbour: grasp shallower so they clear it.
    raised = np.maximum(z0, result["obstacle"] + below_tcp + 0.003)
    result = _merge(result, c.evaluate(np.where(np.isfinite(raised), raised, z0)))
    exposure = (c.top - c.floor) / max(c.wall - c.floor, 1e-6)
    # Something higher close by may lie on the object and pin it as the hand lifts.
    k = int(2 * BURIED_RADIUS_M / GRID_M) | 1
    inner = inner_heights(hmap, seen, c.floor, bed)
    local_max = cv2.dilate(inner, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    buried = np.clip((local_max[cand_cells[:, 0].astype(int), cand_cells[:, 1].astype(int)][:, None] - c.top), 0, None)
    score = (
        0.35 * exposure
        + 0.2 * np.clip(result["clearance"], 0, 0.03) / 0.03
        + 0.15 * (1 - result["width"] / req.max_width_m)
        + 0.15 * (1 - np.clip(result["slope"] / SIDE_SLOPE_MAX, 0, 1))  # steep sides hold: friction cone
        + 0.15 * (1 - result["tilt"] / EDGE_TILT_MAX)  # pads flat on the edges
        - 0.15 * np.clip(buried / 0.03, 0, 1)
    )
    score = np.where(result["ok"], score, -np.inf)
    best = np.argmax(score, axis=1)
    order = np.argsort(-score[np.arange(len(best)), best], kind="stable")
    cam_from_world = np.linalg.inv(req.frame.cam_to_world)
    fr = req.frame.intrinsics
    grasps: list[Grasp] = []
    for i in order:
        k = best[i]
        if not np.isfinite(score[i, k]) or len(grasps) >= req.max_grasps:
            break
        xy = origin[:2] + result["centre"][i, k]
        pos = np.array([xy[0], xy[1], result["z"][i, k]])
        if any(np.linalg.norm(g.position[:2] - pos[:2]) < NMS_M for g in grasps):
            continue
        u, v = project(transform(cam_from_world, pos), fr)
        pixel = (float(u), float(v))
        rotation = top_down_rotation(c.dirs[k])
        grasps.append(Grasp(pos, rotation, float(result["opening"][i, k]), float(score[i, k]), pixel))
    return grasps


@register_proposer("analytic", factory="binpick.perception.analytic:make_analytic")
class AnalyticConfig(ProposerConfig):
    budget_s: ClassVar[float] = 0.3  # it measures ~0.2-0.26 s here

    proposer: Literal["analytic"] = "analytic"


def make_analytic(**_):
    return propose_analytic
