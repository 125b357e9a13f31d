"""Ground-truth top-down grasps from the simulator's own geometry: every object's collision shape and
pose are known, so grasps are found by ray casting against them rather than from an image.

For each object, grasp centres sit below points of its top surface that can be seen from above. Along
each of several horizontal closing directions, two rays find where the pads would first touch the
object. A pair is antipodal when both contact normals lie inside the friction cone of the closing line;
its score is GraspNet's, 1.1 - mu for the smallest mu in 0.2 ... 1.0 that holds it. The pair's width
must fit the stroke, and the fingers, palm and the column above the palm must not touch anything in
the scene, the tote included. Objects that others rest on are labelled too: an earlier rule left them out,
but in grasp trials (`binpick trials`, training objects) grasps on them held as often as any (53 of 56), and
the rule read contact points, which a sleeping pile does not keep, so it left out only some of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from binpick.description.hand import FRANKA_HAND, OPEN_MARGINS_M, HandGeometry

MU_GRID = np.round(np.arange(0.2, 1.01, 0.1), 2)
YAWS = 8
SURFACE_STEP_M = 0.008
POINTS_PER_OBJECT = 24
RAY_BATCH = 8000
CLEARANCE_M = 0.002
TOUCH_M = 0.001
# A grasp whose fingers land against a neighbour (never the part itself or the tote) pushes it aside as it
# descends: a real hand takes such parts (issue 38: 0.44 of the visible parts in 30-part piles had no other
# label), so they are labelled, ranked below every grasp that lands clear.
NUDGE_PENALTY = 1.0


@dataclass(frozen=True)
class Context:
    """Where an object lies, from its contacts: for judging which objects a proposer finds, never for deciding."""

    body: int
    pinned: bool  # another object rests on it (a contact whose normal points down onto it)
    touching: bool  # it touches another object
    walled: bool  # it leans on a wall of the tote (a contact whose normal is not vertical)
    extents_m: tuple[float, float, float]  # its bounding box's sides, smallest first

    @property
    def shape(self) -> str:
        small, mid, large = self.extents_m
        if small < 0.25 * large:
            return "flat"
        return "long" if large > 2 * mid else "compact"


def contexts(client, objects: list[int], totes: tuple[int, ...]) -> list[Context]:
    """Each object's context, from its geometry: a settled pile sleeps, and Bullet keeps no contact points
    between sleeping bodies, so the closest points within TOUCH_M stand for the contacts."""
    boxes = {b: np.array(client.getAABB(b)) for b in objects}
    out = []
    for body in objects:
        lo, hi = boxes[body]
        pinned = touching = walled = False
        for other in objects:
            olo, ohi = boxes[other]
            if other == body or np.any(olo > hi + TOUCH_M) or np.any(ohi < lo - TOUCH_M):
                continue
            hits = client.getClosestPoints(bodyA=body, bodyB=other, distance=TOUCH_M)
            touching |= bool(hits)
            pinned |= any(cp[7][2] < -0.7 for cp in hits)  # the normal on the other points down onto this one
        near = [cp for tote in totes for cp in client.getClosestPoints(bodyA=body, bodyB=tote, distance=TOUCH_M)]
        walled = any(abs(cp[7][2]) < 0.7 for cp in near)
        out.append(Context(body, pinned, touching, walled, tuple(sorted(float(x) for x in hi - lo))))
    return out


@dataclass
class TrueGrasp:
    body: int
    center: np.ndarray  # world frame, the TCP at the grasp
    opening: np.ndarray  # unit, horizontal
    width_m: float  # distance between the two contacts
    opening_m: float  # how far the fingers open before closing
    score: float  # 1.1 - mu; NUDGE_PENALTY less where a finger lands against a neighbour
    mu: float
    nudges: bool = False  # a finger lands against a neighbour and must push it aside
    lean_rad: float = 0.0  # the approach leans this far from the vertical, about the opening axis (signed)


class GraspLabeller:
    def __init__(self, client, hand: HandGeometry = FRANKA_HAND):
        self.c, self.hand = client, hand
        h = hand
        finger_len = h.finger_below_tcp_m + h.palm_above_tcp_m
        self.finger_half = np.array([h.finger_thick_m / 2, h.finger_width_m / 2, finger_len / 2])
        self.palm_half = np.array([h.palm_size_m[1] / 2, h.palm_size_m[0] / 2, h.column_m / 2])
        self.finger_shape = client.createCollisionShape(p.GEOM_BOX, halfExtents=self.finger_half.tolist())
        self.palm_shape = client.createCollisionShape(p.GEOM_BOX, halfExtents=self.palm_half.tolist())

    def label(self, objects: list[int], obstacles: list[int], rng: np.random.Generator, leans=()) -> list[TrueGrasp]:
        """Valid grasps on every object, best first per object. With `leans` (radians), where no level hand fits
        a centre and closing line, the hand leaning about the opening axis by each, either way, is tried too (as
        the tilted proposer leans it): the fingers still close horizontally, the palm swings back over the pile.
        Leaning draws nothing from `rng`, so the level labels are the same with or without it."""
        self._leans = [sign * float(a) for a in leans for sign in (1.0, -1.0)]
        bodies = list(objects) + list(obstacles)
        self._objects = set(objects)
        aabbs = {b: np.array(self.c.getAABB(b)) for b in bodies}
        self._bounds = np.stack([aabbs[b][0] for b in bodies]), np.stack([aabbs[b][1] for b in bodies])
        # Rays start just above the pile, below anything else in the world (the arm above the tote).
        self.ceiling_z = max(float(aabbs[b][1][2]) for b in objects) + 0.01
        out: list[TrueGrasp] = []
        for body in objects:
            found = self._object_grasps(body, aabbs, bodies, rng)
            out += sorted(found, key=lambda g: -g.score)
        return out

    def _surface(self, body: int, aabb: np.ndarray, rng) -> np.ndarray:
        """Points of the body's top that a ray from straight above reaches first."""
        lo, hi = aabb
        xs = np.arange(lo[0] + SURFACE_STEP_M / 2, hi[0], SURFACE_STEP_M)
        ys = np.arange(lo[1] + SURFACE_STEP_M / 2, hi[1], SURFACE_STEP_M)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if len(xy) == 0:
            return np.zeros((0, 3))
        start = np.column_stack([xy, np.full(len(xy), self.ceiling_z)])
        end = np.column_stack([xy, np.full(len(xy), lo[2] - 0.01)])
        hits = self.c.rayTestBatch(start.tolist(), end.tolist())
        pts = np.array([h[3] for h in hits if h[0] == body and h[4][2] > 0.3])  # faces looking up
        if len(pts) > POINTS_PER_OBJECT:
            pts = pts[rng.choice(len(pts), POINTS_PER_OBJECT, replace=False)]
        return pts.reshape(-1, 3)

    def _object_grasps(self, body: int, aabbs: dict, bodies: list[int], rng) -> list[TrueGrasp]:
        surface = self._surface(body, aabbs[body], rng)
        if len(surface) == 0:
            return []
        yaw = (np.arange(YAWS) + rng.uniform()) * np.pi / YAWS
        dirs = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(YAWS)], axis=1)
        tops = np.repeat(surface, YAWS, axis=0)
        d = np.tile(dirs, (len(surface), 1))
        # As deep as the palm allows: it must stay above everything under the hand's footprint.
        z_palm = self._palm_floor(tops, d) - self.hand.palm_above_tcp_m + CLEARANCE_M
        found: dict[int, TrueGrasp] = {}
        for depth in self.hand.grasp_depths_m:  # deep first; shallower where the fingers would hit the object's flanks
            z = np.maximum(tops[:, 2] - depth, z_palm)
            todo = np.flatnonzero(
                (tops[:, 2] - z >= self.hand.min_depth_m) & ~np.isin(np.arange(len(tops)), list(found))
            )
            c = np.column_stack([tops[todo, :2], z[todo]])
            for k, g in zip(todo, self._antipodal(body, c, d[todo], aabbs, bodies)):
                if g is not None:
                    found[k] = g
        if self._leans:  # a leaning hand is not held up by the level palm's floor: as deep as the object allows
            for depth in self.hand.grasp_depths_m:
                todo = np.flatnonzero(~np.isin(np.arange(len(tops)), list(found)))
                c = np.column_stack([tops[todo, :2], tops[todo, 2] - depth])
                for k, g in zip(todo, self._antipodal(body, c, d[todo], aabbs, bodies, self._leans)):
                    if g is not None:
                        found[k] = g
        return list(found.values())

    def _antipodal(self, body, c, d, aabbs, bodies, leans=(0.0,)) -> list[TrueGrasp | None]:
        if len(c) == 0:
            return []
        reach = self.hand.max_width_m / 2 + 0.01
        a, b = c - reach * d, c + reach * d
        fwd = self.c.rayTestBatch(a.tolist(), b.tolist())
        back = self.c.rayTestBatch(b.tolist(), a.tolist())
        out: list[TrueGrasp | None] = []
        for i, (h1, h2) in enumerate(zip(fwd, back)):
            out.append(None)
            if h1[0] != body or h2[0] != body:
                continue  # the line misses the object, or a neighbour is in the way of a pad
            p1, p2, n1, n2 = (np.asarray(v) for v in (h1[3], h2[3], h1[4], h2[4]))
            width = float(np.linalg.norm(p2 - p1))
            if not 0.004 < width <= self.hand.max_width_m - OPEN_MARGINS_M[0]:
                continue
            axis = (p2 - p1) / width
            # Friction cone: each pad pushes along the closing line, so its normal must be within atan(mu).
            cos1, cos2 = float(-n1 @ axis), float(n2 @ axis)
            if min(cos1, cos2) <= 0.1:
                continue
            mu_needed = np.tan(np.arccos(np.clip(min(cos1, cos2), -1, 1)))
            ok = MU_GRID[MU_GRID >= mu_needed - 1e-9]
            if len(ok) == 0:
                continue
            mu = float(ok[0])
            centre = (p1 + p2) / 2
            # The narrowest opening whose fingers descend clear of everything; failing that, the narrowest whose
            # fingers meet only neighbours (the palm clear, nothing on the part itself or the tote).
            for lean in leans:
                clash = {o: self._clash(body, centre, d[i], o, bodies, lean) for o in self._openings(width)}
                clear = [o for o, hit in clash.items() if not hit]
                nudge = [o for o, hit in clash.items() if hit == {"finger_other"}]
                if clear or nudge:
                    score = round(1.1 - mu, 2) - (0.0 if clear else NUDGE_PENALTY)
                    opening = (clear or nudge)[0]
                    out[-1] = TrueGrasp(body, centre, d[i].copy(), width, opening, score, mu, not clear, lean)
                    break
        return out

    def _palm_floor(self, tops: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Highest surface under the palm's footprint at each (point, direction), by rays from above."""
        h = self.hand
        s = np.linspace(-0.5, 0.5, 5) * h.palm_size_m[1]
        t = np.linspace(-0.5, 0.5, 3) * h.palm_size_m[0]
        perp = np.stack([-dirs[:, 1], dirs[:, 0], np.zeros(len(dirs))], axis=1)
        grid = tops[:, None, None, :2] + s[None, :, None, None] * dirs[:, None, None, :2]
        grid = grid + t[None, None, :, None] * perp[:, None, None, :2]
        xy = grid.reshape(-1, 2)
        start = np.column_stack([xy, np.full(len(xy), self.ceiling_z)])
        end = np.column_stack([xy, np.full(len(xy), -1.0)])
        hits = []
        for k in range(0, len(xy), RAY_BATCH):
            hits += self.c.rayTestBatch(start[k : k + RAY_BATCH].tolist(), end[k : k + RAY_BATCH].tolist())
        z = np.array([hit[3][2] if hit[0] >= 0 else -1.0 for hit in hits])
        return z.reshape(len(tops), -1).max(axis=1)

    def _openings(self, width: float) -> list[float]:
        limit = self.hand.max_width_m
        return sorted({min(width + m, limit) for m in OPEN_MARGINS_M if width + OPEN_MARGINS_M[0] <= limit})

    def _clash(self, body, centre, direction, opening_m, bodies, lean: float = 0.0) -> set[str]:
        """What the open hand at this grasp touches: finger_self, finger_other, finger_tote, palm_... (empty:
        nothing). The palm box includes the column above it for the descent. `lean`: the hand turned by this
        about the opening direction (0: level)."""
        h = self.hand
        o = opening_m / 2 + h.finger_thick_m / 2
        yaw = float(np.arctan2(direction[1], direction[0]))
        if lean:
            turn = Rotation.from_rotvec(lean * np.asarray(direction, dtype=float))
            quat = (turn * Rotation.from_euler("z", yaw)).as_quat()
            up = turn.apply([0.0, 0.0, 1.0])  # the hand's back, leaning
            fingers = centre + (self.finger_half[2] - h.finger_below_tcp_m) * up
            palm = centre + (h.palm_above_tcp_m + self.palm_half[2]) * up
        else:
            quat = p.getQuaternionFromEuler([0, 0, yaw])
            fingers = np.array([centre[0], centre[1], centre[2] - h.finger_below_tcp_m + self.finger_half[2]])
            palm = np.array([centre[0], centre[1], centre[2] + h.palm_above_tcp_m + self.palm_half[2]])
        boxes = [
            ("finger", self.finger_shape, fingers + o * direction, self.finger_half),
            ("finger", self.finger_shape, fingers - o * direction, self.finger_half),
            ("palm", self.palm_shape, palm, self.palm_half),
        ]
        lo, hi = self._bounds
        found: set[str] = set()
        for part, shape, where, half in boxes:
            r = float(np.linalg.norm(half)) + CLEARANCE_M
            near = np.flatnonzero(np.all((where + r >= lo) & (where - r <= hi), axis=1))
            for other in (bodies[k] for k in near):
                who = "self" if other == body else "other" if other in self._objects else "tote"
                if f"{part}_{who}" in found:
                    continue
                hits = self.c.getClosestPoints(
                    bodyA=other,
                    bodyB=-1,
                    distance=CLEARANCE_M,
                    collisionShapeB=shape,
                    collisionShapePositionB=where.tolist(),
                    collisionShapeOrientationB=quat,
                )
                if hits:
                    found.add(f"{part}_{who}")
                    if who != "other" or part == "palm":
                        return found  # neither clear nor a nudge: no need to look further
        return found
