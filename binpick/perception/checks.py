"""The checks every proposer's candidates pass before anything moves, plugins included: what the depth image
can tell of a top-down grasp.

- Friction cone: along the closing line, the part's sides within the pads' lower band must stand steep
  enough that the squeeze holds them. A side that leans back by r per unit height (and turns by t per unit
  across the pad) has its normal atan(sqrt(r^2 + t^2)) from the closing line; past the cone of the pads'
  friction, less a margin, the squeeze pushes the part out along the approach instead of holding it. This
  is also what rules out a pinch on a slope above the part's widest section: there the side leans back.
- Depth: the pads must overlap the part by at least the hand's least depth.
- Swept volume: both fingers' footprints must be clear of everything down to the fingertips, and the
  palm's down to its underside, along the whole descent (straight down, so the footprint's prism). The
  tote's walls, sloped faces and corner inserts are checked on their own (the cell knows its tote's shape and
  where it stands): a palm that meets a wall
  top stops the arm, where one that brushes a light part pushes it aside and usually still grasps.

Sensing only: the depth image, as a height map, and the hand's geometry.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from binpick.core.base_config import Strict
from binpick.perception.grasp import Grasp, PerceptionRequest
from binpick.perception.heightmap import GRID_M, floor_flattened, height_map, heights_at, tote_bed

TOP_DOWN_COS = math.cos(math.radians(25))  # steeper approaches are checked; tilted ones pass unchecked
LINES = np.array([-0.4, 0.0, 0.4])  # lines under the pad's width, as shares of it
BAND_M = 0.01  # the pads' lower band: where they meet a part whose sides lean
BAND_ABOVE_TIP_M = 0.001
PALM_LINES = 5


def _runs(prof: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per grasp and line: the extent [a, b] (m, from the centre) of the material above z that holds the
    centre, and whether the centre holds any."""
    mid = prof.shape[-1] // 2
    occupied = prof > z[:, None, None]
    right = np.cumprod(occupied[..., mid:], axis=-1).sum(axis=-1)
    left = np.cumprod(occupied[..., mid::-1], axis=-1).sum(axis=-1)
    return -(left - 0.5) * GRID_M, (right - 0.5) * GRID_M, left > 0


def _box_max(hmap, wall: float, centres, d, q, across: tuple[float, float], half_along: float) -> np.ndarray:
    """The highest point under each grasp's box spanning `across` (from, to) across the fingers and
    +-half_along along the closing line, the walls beyond the tote's interior included."""
    s = np.arange(-half_along, half_along + 1e-9, GRID_M)
    t = np.linspace(across[0], across[1], PALM_LINES)
    xy = centres[:, None, None] + t[None, :, None, None] * q[:, None, None] + s[None, None, :, None] * d[:, None, None]
    return heights_at(hmap, xy / GRID_M, wall).max(axis=(1, 2))


def assess(req: PerceptionRequest, grasps: list[Grasp], friction: float, margin_deg: float, clearance_m: float):
    """Per grasp: the checks it fails (all of them, in the order above; none when it passes), the sides of its
    own x on which the camera would meet something, and how far above the grasp the hand first meets a surface
    the image shows (`first_contact`)."""
    if not grasps:
        return [], [], []
    hmap, _, lo = height_map(req)
    wall = float(req.roi_max[2])
    pose = _poses(grasps, req.hand)
    jaw = _jaw(req, pose, hmap, lo, wall)
    room = _room(req, pose, hmap, lo, wall)
    limit = math.tan(max(math.atan(friction) - math.radians(margin_deg), 0.0))
    reasons = [_failed(k, req.hand, pose, jaw, room, limit, clearance_m) for k in range(len(grasps))]
    # Which way the hand may face: the side (of the grasp's own x) on which the camera would meet something.
    blocked = []
    for k in range(len(grasps)):
        top_k = pose["pos"][k, 2] + req.hand.camera_above_tcp_m - clearance_m
        sides = [side * pose["q_sign"][k] for side, c in zip((1.0, -1.0), room["camera"]) if c[k] > top_k]
        blocked.append(sorted(int(round(x)) for x in sides))
    return reasons, blocked, first_contact(req.hand, pose, jaw, room)


def first_contact(hand, pose: dict, jaw: dict, room: dict) -> list[float | None]:
    """Per top-down grasp, how far above the grasp (m, along the descent) the hand first meets a surface the image
    shows: the fingertips on the part between them or on what lies under their own paths, or the palm or the
    camera on the pile or a wall (the lower of the camera's two sides: the planner turns the hand away from the
    other); None for a tilted grasp, which the checks do not see. The gentle descent starts above it
    (motion.contact_from)."""
    z = pose["pos"][:, 2]
    fingers = np.maximum(jaw["top"], jaw["finger"]) - jaw["tip"]
    palm = np.maximum(room["palm"], room["walls"]) - (z + hand.palm_above_tcp_m)
    camera = np.minimum(room["camera"][0], room["camera"][1]) - (z + hand.camera_above_tcp_m)
    above = np.maximum(np.maximum(fingers, palm), camera)
    return [float(a) if down >= TOP_DOWN_COS and np.isfinite(a) else None for a, down in zip(above, pose["down"])]


def _poses(grasps: list[Grasp], hand) -> dict:
    """Each grasp's centre, how far it points down, its opening direction d and the direction q across it."""
    pos = np.array([g.position for g in grasps])
    d = np.array([g.rotation[:2, 1] for g in grasps])
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    q = np.stack([-d[:, 1], d[:, 0]], axis=1)
    half_jaw = np.array([g.width_m for g in grasps]) / 2
    return dict(
        pos=pos, d=d, q=q, half_jaw=half_jaw, down=np.array([-g.rotation[2, 2] for g in grasps]),
        half_open=np.minimum(half_jaw + hand.open_margin_m / 2, hand.max_width_m / 2),  # as the fingers descend
        q_sign=np.array([g.rotation[:2, 0] @ qq for g, qq in zip(grasps, q)]),  # +1: q is the grasp's own x
    )  # fmt: skip


def _jaw(req: PerceptionRequest, pose: dict, hmap, lo, wall: float) -> dict:
    """The depth profile along each grasp's closing line (three lines across the pads): what lies between the
    pads, how its sides lean and turn under them, and the highest point under either finger's path."""
    hand, pos, d, q, half_jaw = req.hand, pose["pos"], pose["d"], pose["q"], pose["half_jaw"]
    reach = req.max_width_m / 2 + hand.finger_thick_m + GRID_M
    s = np.arange(-reach, reach + 1e-9, GRID_M)
    s = s - s[len(s) // 2]  # the middle sample on the centre
    offsets = LINES * hand.finger_width_m
    xy = (pos[:, None, None, :2] - lo[:2] + offsets[None, :, None, None] * q[:, None, None]
          + s[None, None, :, None] * d[:, None, None])  # fmt: skip
    prof = heights_at(hmap, xy / GRID_M, wall)  # (G, L, S)
    tip = pos[:, 2] - hand.finger_below_tcp_m
    top = np.max(np.where(np.abs(s) <= half_jaw[:, None, None], prof, -np.inf), axis=(1, 2))
    z0 = tip + BAND_ABOVE_TIP_M
    z1 = np.maximum(np.minimum(tip + BAND_M, top - 0.001), z0 + GRID_M)
    a0, b0, filled = _runs(prof, z0)
    a1, b1, _ = _runs(prof, z1)
    dz = (z1 - z0)[:, None]
    lean = np.maximum((a1 - a0) / dz, (b0 - b1) / dz)  # (G, L): how far a side leans back per unit height
    lean = np.where(filled, lean, 0.0).max(axis=1)
    step = (LINES[1] - LINES[0]) * hand.finger_width_m
    turn = np.zeros(len(pos))
    for i, j in ((0, 1), (1, 2)):
        both = filled[:, i] & filled[:, j]
        spread = np.maximum(np.abs(a0[:, i] - a0[:, j]), np.abs(b0[:, i] - b0[:, j])) / step
        turn = np.maximum(turn, np.where(both, spread, 0.0))
    # Fingers: their footprints at the opening, prism down to the tips; the floor's noise is floor.
    solid = floor_flattened(prof, float(req.roi_min[2]))
    finger = np.full(len(pos), -np.inf)
    for sign in (-1.0, 1.0):
        band = (np.abs(s)[None, :] >= pose["half_open"][:, None]) & (np.abs(s)[None, :] <= pose["half_open"][:, None] +
                                                                    hand.finger_thick_m)  # fmt: skip
        side = (np.sign(s)[None, :] == sign) & band
        finger = np.maximum(finger, np.max(np.where(side[:, None, :], solid, -np.inf), axis=(1, 2)))
    centre = prof[:, 1, len(s) // 2]
    # The part's extent along the closing line, over the pads' band and across their width: where the fingers meet it.
    near = np.where(filled, np.minimum(a0, a1), np.inf).min(axis=1)
    far = np.where(filled, np.maximum(b0, b1), -np.inf).max(axis=1)
    return dict(tip=tip, top=top, centre=centre, filled=filled, lean=lean, turn=turn, finger=finger, near=near, far=far)


def extents(req: PerceptionRequest, grasps: list[Grasp]) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp, where along its opening direction (m from its centre, signed) the part between the pads begins and
    ends in the depth image, at the height the pads meet it; inf and -inf where nothing lies at the centre."""
    hmap, _, lo = height_map(req)
    jaw = _jaw(req, _poses(grasps, req.hand), hmap, lo, float(req.roi_max[2]))
    return jaw["near"], jaw["far"]


def _room(req: PerceptionRequest, pose: dict, hmap, lo, wall: float) -> dict:
    """The highest point under the palm (the pile's and the tote's own surface) and under the camera's box on
    either side of the hand."""
    hand, d, q = req.hand, pose["d"], pose["q"]
    # The palm is 20 cm long: near a wall it meets the wall's top before the fingers reach the part.
    centres = pose["pos"][:, :2] - lo[:2]
    across, along = hand.palm_size_m
    palm = _box_max(hmap, wall, centres, d, q, (-across / 2, across / 2), along / 2)
    bed = tote_bed(req, hmap.shape)
    bed = np.full_like(hmap, lo[2]) if bed is None else bed
    walls = _box_max(bed, wall, centres, d, q, (-across / 2, across / 2), along / 2)
    # The camera hangs off one side (the hand's +x, the grasp's -x when the planner turns the hand half a turn).
    camera = [_box_max(hmap, wall, centres, d, q, tuple(sign * a for a in hand.camera_across_m),
                       hand.camera_half_along_m) for sign in (1.0, -1.0)]  # fmt: skip
    return dict(palm=palm, walls=walls, camera=camera)


def _failed(k: int, hand, pose: dict, jaw: dict, room: dict, limit: float, clearance_m: float) -> list[str]:
    """The checks grasp k fails, in the order above."""
    pos, tip = pose["pos"], jaw["tip"]
    if pose["down"][k] < TOP_DOWN_COS:
        return []
    if not jaw["filled"][k, 1] or jaw["centre"][k] <= tip[k]:
        return ["nothing between the pads"]
    if jaw["top"][k] - tip[k] < hand.min_depth_m:
        return ["too shallow"]
    failed = []
    if jaw["finger"][k] > tip[k] - clearance_m:
        failed.append("fingers blocked on the way down")
    palm_z = pos[k, 2] + hand.palm_above_tcp_m - clearance_m
    if room["walls"][k] > palm_z:
        failed.append("palm meets a wall on the way down")
    if room["palm"][k] > palm_z:
        failed.append("palm blocked on the way down")
    if min(room["camera"][0][k], room["camera"][1][k]) > pos[k, 2] + hand.camera_above_tcp_m - clearance_m:
        failed.append("camera blocked on the way down")
    if math.hypot(jaw["lean"][k], jaw["turn"][k]) > limit:
        failed.append("outside the friction cone")
    return failed


CHECKS = {  # config name: the verdict of a grasp that fails it
    "between": "nothing between the pads",
    "depth": "too shallow",
    "fingers": "fingers blocked on the way down",
    "walls": "palm meets a wall on the way down",
    "palm": "palm blocked on the way down",
    "camera": "camera blocked on the way down",
    "cone": "outside the friction cone",
}


def screen(req: PerceptionRequest, grasps: list[Grasp], cfg) -> tuple[list[Grasp], dict[str, int]]:
    """The grasps that pass the checks in cfg.use (mode drop), or all of them (mode note), each with its verdict
    in info["check"]: "pass" or every check it fails, the ones not in use included, joined by "; "; and how
    many grasps failed each check. In mode drop, a grasp loses cfg.demote_weight of its score for each check in
    cfg.demote that it fails."""
    if cfg.mode == "none" or not grasps:
        return grasps, {}
    reasons, blocked, contact = assess(req, grasps, cfg.friction, cfg.cone_margin_deg, cfg.clearance_m)
    used = {CHECKS[name] for name in cfg.use}
    demoted = {CHECKS[name] for name in cfg.demote} - used if cfg.mode == "drop" else set()
    failed: dict[str, int] = {}
    out = []
    for g, why, sides, above in zip(grasps, reasons, blocked, contact):
        for w in why:
            failed[w] = failed.get(w, 0) + 1
        if cfg.mode == "note" or not used.intersection(why):
            info = {**g.info, "check": "; ".join(why) or "pass"}
            if sides and cfg.mode == "drop" and "camera" in cfg.use:
                info["camera_blocked"] = sides  # +1: the camera on the grasp's +x side would hit; -1: on its -x
            if above is not None:
                info["first_contact_m"] = round(above, 4)
            score = g.score - cfg.demote_weight * len(demoted.intersection(why))
            out.append(Grasp(g.position, g.rotation, g.width_m, score, g.pixel, info))
    return out, failed


class GraspCheckConfig(Strict):
    """The checks every proposer's candidates pass before the cell plans them (perception/checks.py): what the
    depth image tells of a top-down grasp. Their compute is part of perception's."""

    mode: Literal["drop", "note", "none"] = Field(
        "drop",
        description="drop: candidates that fail a check are not planned; note: each candidate carries its verdict "
        "(the executed grasp's is in the report as `check`) but none is dropped, to measure them; none: no checks.",
    )
    friction: float = Field(
        1.2,
        gt=0,
        le=5.0,
        description="Pad-on-part friction the cell is built for (its spec, not the simulator's state): the cone a "
        "side's normal must lie in.",
    )
    cone_margin_deg: float = Field(
        10.0, ge=0, le=45.0, description="Margin inside the friction cone, for the height map's 3 mm cells."
    )
    clearance_m: float = Field(
        0.002, ge=0, le=0.05, description="Least gap under the fingertips and the palm along the descent."
    )
    preshape: bool = Field(
        False,
        description="Before the checks, centre each top-down grasp on the part's extent between the pads in the depth "
        "image and open it just wider (perception/preshape.py), so that both fingers meet the part together.",
    )
    along_walls: bool = Field(
        False,
        description="Before the checks, add for each top-down grasp near a wall a copy turned to close along that "
        "wall, re-centred and sized from the depth image (perception/along_walls.py), ranked just below it: the "
        "palm's short side then faces the wall its long side would meet.",
    )
    use: list[Literal["between", "depth", "walls", "camera", "fingers", "palm", "cone"]] = Field(
        default_factory=lambda: ["between", "depth", "walls", "camera"],
        description="The checks that drop a grasp in mode drop (mode note notes them all): between (part between "
        "the pads), depth (overlap), walls (the palm's footprint against the tote's walls), camera (the wrist "
        "camera's side, or the hand turns), fingers and palm (their footprints against the pile), cone (sides "
        "inside the friction cone). Why these four: docs/tuning.md.",
    )
    demote: list[Literal["fingers", "palm", "cone"]] = Field(
        default_factory=list,
        description="Checks (of those not in use) whose failure takes demote_weight off a grasp's score, each, "
        "in mode drop: the grasp is still tried where nothing that passes them is left.",
    )
    demote_weight: float = Field(
        0.0, ge=0, le=2.0, description="Score taken off a grasp for each check in demote that it fails."
    )
