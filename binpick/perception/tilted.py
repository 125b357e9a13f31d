"""Tilted grasps from the wrist depth image: parts against walls and in corners, where a level hand's palm
would meet the wall or a taller neighbour below the rim.

The fingers still close horizontally; the approach leans away from the vertical about the opening axis,
so the palm swings back over the pile and the fingertips reach down beside the wall. Each candidate
(centre x opening direction x lean) keeps the analytic baseline's tests of the object between the pads;
the hand's own clearance is checked by points sampled over the fingers, the palm and the wrist, at the
grasp and along the descent, each of which must lie above the height map (beyond the tote's interior,
above the rim).
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache
from typing import ClassVar, Literal

import numpy as np
from scipy.spatial.transform import Rotation

from binpick.core.geometry import project, snap, transform
from binpick.description.hand import OPEN_MARGINS_M, HandGeometry
from binpick.perception.analytic import (
    ANGLES,
    EDGE_TILT_MAX,
    MAX_CANDIDATES,
    NMS_M,
    Candidates,
    blurred,
)
from binpick.perception.grasp import Grasp, PerceptionRequest, top_down_rotation
from binpick.perception.heightmap import GRID_M, grasp_centres, height_map, heights_at, tote_bed
from binpick.perception.proposers import ProposerConfig, register_proposer

LEANS_RAD = tuple(np.deg2rad(d) for d in (30.0, 50.0))
CLEAR_M = 0.004  # every sampled point of the hand this far above the height map
DESCENT_M = (0.03, 0.07)  # the hand checked again this far back along the approach
CAMERA_TALL_M = 0.02  # the camera box's height above its underside (robots/: camera_body)
DEPTHS_M = (0.025, 0.015)  # TCP below the local top, deep first


@cache
def hand_points(hand: HandGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Points on the configured hand in its own frame (x across the fingers, y opening, z approach; TCP at
    0) with the fingers closed, and per point the side its finger moves to as the hand opens (0 off the
    fingers). Long fingers put the palm, the body, the wrist and the camera further from the TCP."""
    thick, width, palm = blurred(hand)
    above = hand.palm_above_tcp_m
    fx = np.linspace(-width / 2, width / 2, 2)
    fz = np.linspace(-above, hand.finger_below_tcp_m, 4)
    pts, side = [], []
    for s in (-1.0, 1.0):
        pts += [(x, s * t, z) for x in fx for t in (0.0, thick) for z in fz]
        side += [s] * (len(fx) * 2 * len(fz))
    px = np.linspace(-palm[0] / 2, palm[0] / 2, 3)
    py = np.linspace(-palm[1] / 2, palm[1] / 2, 5)
    for z in (-above, -above - hand.body_tall_m):
        pts += [(x, y, z) for x in px for y in py]
    w, z = hand.wrist_half_m, -above - hand.body_tall_m - 0.02
    pts += [(x, y, z) for x in (-w, 0.0, w) for y in (-w, 0.0, w)]
    # The wrist camera's box, on either side: the planner may turn the hand by half a turn.
    near, far = hand.camera_across_m
    along = hand.camera_half_along_m
    cam_z = (-hand.camera_above_tcp_m, -hand.camera_above_tcp_m - CAMERA_TALL_M)
    pts += [(x, y, z) for x in (-far, -near, near, far) for y in (-along, 0.0, along) for z in cam_z]
    side += [0.0] * (len(pts) - len(side))
    return np.array(pts), np.array(side)


def _rotations() -> np.ndarray:
    """(ANGLES, leans, 3, 3): per opening direction, the hand leaning either way about it by each lean."""
    out = np.zeros((ANGLES, 2 * len(LEANS_RAD), 3, 3))
    for k in range(ANGLES):
        theta = k * np.pi / ANGLES
        y = np.array([np.cos(theta), np.sin(theta), 0.0])
        level = top_down_rotation(y[:2])
        leans = [sign * lean for lean in LEANS_RAD for sign in (-1.0, 1.0)]
        out[k] = [Rotation.from_rotvec(a * y).as_matrix() @ level for a in leans]
    return snap(out)


ROTATIONS = _rotations()
CHUNK = 512  # candidate pairs checked at once: bounds the memory of the point clouds


def propose_tilted(req: PerceptionRequest) -> list[Grasp]:
    with np.errstate(invalid="ignore"):
        return _propose(req)


def _propose(req: PerceptionRequest) -> list[Grasp]:
    hmap, seen, origin = height_map(req)
    floor, wall = float(req.roi_min[2]), float(req.roi_max[2])
    cells = grasp_centres(hmap, seen, floor, MAX_CANDIDATES, tote_bed(req, hmap.shape))
    if len(cells) == 0:
        return []
    c = Candidates(hmap, cells, req)
    # The same profiles with the walls' faces and beyond as floor: a part flush with a wall ends there.
    open_walls = hmap.copy()
    open_walls[[0, -1], :], open_walls[:, [0, -1]] = floor, floor
    flush = Candidates(open_walls, cells, replace(req, roi_max=np.append(req.roi_max[:2], floor)))
    exposure = (c.top[:, 0] - floor) / max(wall - floor, 1e-6)
    best: dict[int, tuple[float, tuple]] = {}
    for depth in DEPTHS_M:
        z = np.maximum(c.top - depth, floor + req.hand.finger_below_tcp_m + 0.004)  # (C, 1)
        a, b, closed, edge_tilt = c.run(z)
        width = b - a
        fits = closed & (width + 0.01 <= req.max_width_m) & (width > 0.004) & (edge_tilt < EDGE_TILT_MAX)
        fits &= c.top - z >= req.hand.min_depth_m
        fits &= c.palm > z + req.hand.palm_above_tcp_m - CLEAR_M  # only where a level palm meets something
        ii, kk = np.nonzero(fits)
        keep = np.array([i not in best for i in ii], dtype=bool)
        ii, kk = ii[keep], kk[keep]
        # Centred on the material both ways: along the opening, and across it (the pads on its middle).
        across = (kk + ANGLES // 2) % ANGLES
        centre = c.centers[ii] + ((a + b)[ii, kk] / 2)[:, None] * c.dirs[kk]
        a_x, b_x, closed_x, _ = flush.run(z)
        centre += np.where(closed_x[ii, across], (a_x + b_x)[ii, across] / 2, 0.0)[:, None] * c.dirs[across]
        tcp = np.concatenate([centre + origin[:2], z[ii]], axis=1)
        for margin in OPEN_MARGINS_M:
            opening = np.minimum(width[ii, kk] + margin, req.max_width_m)
            gap = _clearance(hmap, wall, origin, tcp, kk, opening, req.hand)  # (N, leans)
            j = np.argmax(gap, axis=1)
            g = gap[np.arange(len(j)), j]
            for n in np.nonzero(g > CLEAR_M)[0]:
                i, k = int(ii[n]), int(kk[n])
                R = ROTATIONS[k, j[n]]
                lean = float(np.arccos(np.clip(-R[2, 2], -1.0, 1.0)))
                w = float(width[i, k])
                score = 0.5 * exposure[i] + 0.3 * min(float(g[n]), 0.03) / 0.03 + 0.2 * (1 - w / req.max_width_m)
                score -= 0.1 * lean
                if i not in best or score > best[i][0]:
                    best[i] = (score, (tcp[n], R, float(opening[n])))
    return _select(req, best)


def _clearance(hmap, wall, origin, tcp, kk, opening, hand: HandGeometry) -> np.ndarray:
    """The lowest gap between the hand and the height map, per candidate and lean, over the hand at the
    grasp and along its descent; negative where the hand would meet something."""
    points, sides = hand_points(hand)
    out = np.empty((len(kk), ROTATIONS.shape[1]))
    for s in range(0, len(kk), CHUNK):
        sl = slice(s, s + CHUNK)
        pts = np.broadcast_to(points, (len(kk[sl]), *points.shape)).copy()
        pts[..., 1] += sides * (opening[sl, None] / 2)
        R = ROTATIONS[kk[sl]]  # (N, L, 3, 3)
        world = np.einsum("nlij,npj->nlpi", R, pts) + tcp[sl, None, None, :]
        approach = R[..., 2][:, :, None, :]  # (N, L, 1, 3)
        world = np.concatenate([world] + [world - approach * d for d in DESCENT_M], axis=2)
        ground = heights_at(hmap, (world[..., :2] - origin[:2]) / GRID_M, wall)
        out[sl] = snap(np.min(world[..., 2] - ground, axis=2))  # a SIMD path's last bit must not flip a test
    return out


def hand_gap(hmap, wall, origin, tcp, R, opening: float, hand: HandGeometry, offsets=(), fingers=True) -> float:
    """The lowest gap between one pose of the configured hand (fingers `opening` apart) and the height
    map, over the hand at tcp and shifted by each of `offsets` (world vectors); negative where it would meet
    something. Without `fingers`, the hand's body alone: for a pose where the fingertips are meant to touch."""
    points, sides = hand_points(hand)
    pts = points.copy()
    pts[:, 1] += sides * opening / 2
    if not fingers:
        pts = pts[sides == 0]
    world = pts @ np.asarray(R).T + tcp
    world = np.concatenate([world, *(world + np.asarray(o) for o in offsets)])
    return float(snap(np.min(world[:, 2] - heights_at(hmap, (world[:, :2] - origin[:2]) / GRID_M, wall))))


def _select(req: PerceptionRequest, best: dict) -> list[Grasp]:
    cam_from_world = np.linalg.inv(req.frame.cam_to_world)
    grasps: list[Grasp] = []
    for score, (pos, R, opening) in sorted(best.values(), key=lambda s: (-s[0], *s[1][0].tolist())):
        if len(grasps) >= req.max_grasps:
            break
        if any(np.linalg.norm(g.position[:2] - pos[:2]) < NMS_M for g in grasps):
            continue
        u, v = project(transform(cam_from_world, pos), req.frame.intrinsics)
        grasps.append(Grasp(pos, R, float(opening), float(score), (float(u), float(v)), {"tilted": True}))
    return grasps


@register_proposer("tilted", factory="binpick.perception.tilted:make_tilted")
class TiltedConfig(ProposerConfig):
    budget_s: ClassVar[float] = 0.5  # recovery.tilted_budget_s, the slot the recovery ladder gives it

    proposer: Literal["tilted"] = "tilted"


def make_tilted(**_):
    return propose_tilted
