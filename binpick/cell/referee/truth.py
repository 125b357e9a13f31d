"""The door to the simulator's ground truth. Every question about where the parts really are, what the fingers
really hold and what the hand really touched is asked here, and the answers go into the pick's event and the
report, never into what the cell does next (tests/house/test_truth_door.py checks both).

The pick cycle tells the referee its moments (aim, close, lift, release); the referee notes what happened and
writes its verdict into the event. The judge (a released part, once it rests), the drops and the forensics
are the referee's rooms beside it.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from binpick.cell.referee.forensics import Forensics
from binpick.cell.referee.judge import Judge
from binpick.cell.workcell import (
    FLAT_M,
    FLAT_REASON,
    HELD_MIN_WIDTH_M,
    PILE_ABOVE_RIM_M,
    TOTE_RGBA,
    WALL_NEAR_M,
    ObjectInfo,
    Pose,
    SceneInfo,
)
from binpick.sim.scene import SceneObject

DETAILS = {
    "collision": "approach blocked, nothing between the fingers",
    "slipped": "lost during lift",
    "empty_grasp": "nothing between the fingers after closing",
}


def lift_failure(held_at_close: bool, held_after_lift: bool, collision: bool) -> str | None:
    """Why a grasp did not leave the pile with its object, or None when it did."""
    if held_at_close and held_after_lift:
        return None
    if held_at_close:
        return "slipped"
    return "collision" if collision else "empty_grasp"


class Referee:
    def __init__(self, wc, clock=None, tally=None, rest_timeout_s: float = 0.0):
        """With a clock, the referee of an episode: its forensics note each grasp, and its judge tallies each
        pick (`tally`) once the part rests. Without, it only answers where the parts are."""
        self.wc = wc
        self.forensics = Forensics(wc, clock) if clock is not None else None
        self.judge = Judge(clock, wc.world, self.delivered, tally, rest_timeout_s) if clock is not None else None
        self.held: SceneObject | None = None  # what the fingers hold since they closed
        self.reason: str | None = None  # why the grasp did not leave the pile with its part (lift_failure)
        self.still_held = False  # the part was still between the fingers when they opened

    def spawned(self) -> int:
        return len(self.wc.objects)

    # ---- the pick's moments, told by the cycle ------------------------------------------------------
    def count_pile(self, ev) -> None:
        ev.pile = len(self.in_source())

    def aim(self, ev, plan) -> None:
        """The hand sets off for a plan's grasp: the object it aims at, for the record and the forensics."""
        ev.object = plan.target.name if plan.target else None
        notes = self.forensics.aim(plan.target, plan.grasp)
        if plan.target is not None:
            notes["around"] = self.surroundings(plan.target)

    def touched_tote(self, ev) -> None:
        """The approach ended: an arm against a tote wall was a collision too."""
        ev.collision = ev.collision or self.arm_hits_tote()

    def closed(self, ev) -> None:
        """The fingers have closed: what they hold."""
        self.held = self.held_object()
        if self.held is not None:
            ev.object = self.held.name
        self.forensics.closed(self.held)

    def lifted(self, ev) -> None:
        self.forensics.lifted()
        held = self.held is not None
        self.reason = lift_failure(held, held and self.held_object() is not None, ev.collision)

    def lost(self, ev) -> None:
        """The cell felt nothing in the fingers after the lift: why, as the simulator saw it."""
        ev.reason = self.reason or "empty_grasp"
        ev.detail = DETAILS[ev.reason] if self.reason else "the fingers closed on nothing the cell could feel"

    def reflex_tripped(self, stage: str) -> None:
        """The reflex stopped the arm this step: the forensics note what it pressed on."""
        self.forensics.reflex(stage)

    def reflexed(self, ev) -> None:
        """The arm's collision reflex ended the attempt: what it had closed on, for the record."""
        ev.reason = "reflex"
        held = self.held_object()
        if held is not None:
            ev.object = held.name

    def releasing(self) -> None:
        self.still_held = self.held is not None and self.held_object() is self.held
        self.forensics.releasing()

    def released(self, ev) -> None:
        """The fingers opened over the destination: judged now where the part never left the pile, else once
        the part rests."""
        if self.reason is not None:  # the fingers felt something, but the object had stayed in the pile
            ev.reason, ev.detail = self.reason, DETAILS[self.reason]
            self.judge.done(ev)
        else:
            self.judge.later(ev, self.held.body, self.still_held)

    # ---- where things are -------------------------------------------------------------------------
    def in_source(self) -> list[SceneObject]:
        source, world = self.wc.source, self.wc.world
        return [
            o for o in self.wc.objects if source.contains(world.body_position(o.body), above_rim_m=PILE_ABOVE_RIM_M)
        ]

    def delivered(self, body: int) -> bool:
        return self.wc.destination.contains(self.wc.world.body_position(body), above_rim_m=PILE_ABOVE_RIM_M)

    def where_left(self) -> list[dict]:
        """Each object still in the source: where it lies, how close it comes to the walls (its bounding
        box's gap to the foot of the nearest wall along x and along y) and to a corner insert, and whether it
        lies flat, for the review of why it was left."""
        out = []
        for o in sorted(self.in_source(), key=lambda o: o.name):
            gaps, place, top = self.place(o)
            entry = {
                "name": o.name,
                "position_m": [round(float(x), 3) for x in self.wc.world.body_position(o.body) - self.wc.source.center],
                "wall_gaps_m": [round(float(max(g, 0.0)), 3) for g in gaps],
                "top_m": round(float(top), 3),
                "place": place,
            }
            if top < FLAT_M:
                entry["reach"] = FLAT_REASON
            out.append(entry)
        return out

    def place(self, o: SceneObject) -> tuple[np.ndarray, str, float]:
        """An object's bounding box's gaps to the foot of the nearest wall along x and y, whether that puts it in
        the open, at a wall or in a corner, and its top above the floor."""
        shape = self.wc.source.shape
        floor = np.asarray(shape.floor)
        lo, hi = self.bounds(o)
        rel_lo, rel_hi = lo - self.wc.source.center, hi - self.wc.source.center
        gaps = np.minimum(floor - rel_hi[:2], rel_lo[:2] + floor)
        near = int(np.count_nonzero(gaps < WALL_NEAR_M))
        if shape.corner_m > 0 and float(np.sum(gaps)) < shape.corner_m + WALL_NEAR_M:
            near = 2  # against a corner insert
        return gaps, ("open", "wall", "corner")[near], float(rel_hi[2])

    def surroundings(self, o: SceneObject) -> dict:
        """Where the target of a grasp lies as the hand sets off: its place and gap to the walls, and the gap to
        its nearest neighbour (at most 5 cm looked for), for the causes' tables."""
        gaps, place, _ = self.place(o)
        c = self.wc.world.client
        gap = min((min((cp[8] for cp in c.getClosestPoints(o.body, other.body, 0.05)), default=0.05)
                   for other in self.wc.objects if other.body != o.body), default=0.05)  # fmt: skip
        return {"place": place, "wall_mm": round(max(float(np.min(gaps)), 0.0) * 1000, 1),
                "neighbour_mm": round(max(float(gap), 0.0) * 1000, 1)}  # fmt: skip

    def bounds(self, o: SceneObject) -> tuple[np.ndarray, np.ndarray]:
        """The world box around an object's mesh where it lies now. Bullet's own box for a body of several
        convex parts can stand 4 cm proud of the part."""
        if o.mesh is None:
            lo, hi = self.wc.world.client.getAABB(o.body)
            return np.asarray(lo), np.asarray(hi)
        pos, orn = self.wc.world.client.getBasePositionAndOrientation(o.body)
        R = np.reshape(self.wc.world.client.getMatrixFromQuaternion(orn), (3, 3))
        v = np.asarray(o.mesh.vertices) @ R.T + pos
        return v.min(axis=0), v.max(axis=0)

    def where(self, body: int) -> str:
        """Where an object lies: inside the source tote, inside the destination tote, or dropped (on a rim, or
        outside both). Inside has no margin: a part on a wall's top is not in the tote. A part on a pile that
        tops the rim is in its tote."""
        pos = self.wc.world.body_position(body)
        if self.delivered(body):
            return "destination"
        if self.wc.source.contains(pos, above_rim_m=PILE_ABOVE_RIM_M):
            return "source"
        return "dropped"

    def accounting(self) -> dict[str, int]:
        """Where every spawned object is: source tote, destination tote, or dropped outside both."""
        counts = Counter(self.where(o.body) for o in self.wc.objects)
        return {k: counts.get(k, 0) for k in ("source", "destination", "dropped")}

    def object_at(self, point) -> SceneObject | None:
        """The object whose surface is nearest a point, within 3 cm."""
        best, best_d = None, 0.03
        for o in self.wc.objects:
            d = self.wc.world.distance_to(o.body, point, best_d)
            if d < best_d:
                best, best_d = o, d
        return best

    def held_object(self) -> SceneObject | None:
        if self.wc.robot.gripper_width() < HELD_MIN_WIDTH_M:
            return None
        for o in self.wc.objects:
            if self.wc.robot.fingers_touching(o.body):
                return o
        return None

    def arm_hits_tote(self) -> bool:
        return any(self.wc.robot.touching(b) for b in (*self.wc.source.bodies, *self.wc.destination.bodies))

    def body_position(self, body: int) -> np.ndarray:
        return self.wc.world.body_position(body)

    # ---- for observers ---------------------------------------------------------------------------
    def describe(self) -> SceneInfo:
        c = self.wc.world.client
        objects = [
            ObjectInfo(o.body, o.name, o.extents_m, o.mesh, tuple(c.getVisualShapeData(o.body)[0][7]))
            for o in self.wc.objects
        ]
        totes = {"source": self.wc.source, "destination": self.wc.destination}
        totes = {name: (t.center, t.shape, TOTE_RGBA[name]) for name, t in totes.items()}
        from binpick.description.hand import HandGeometry

        hand = HandGeometry.of(self.wc.cfg.robot.gripper)
        return SceneInfo(totes, self.wc.robot.urdf, dict(self.wc.robot.links), objects, hand)

    def poses(self, links: list[int]) -> tuple[dict[int, Pose], dict[int, Pose]]:
        """World poses of the given robot links and of every object."""
        link_poses = {i: Pose(*self.wc.robot.link_pose(i)) for i in links}
        object_poses = {o.body: Pose(*self.wc.world.body_pose(o.body)) for o in self.wc.objects}
        return link_poses, object_poses
