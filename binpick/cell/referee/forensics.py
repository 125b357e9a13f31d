"""Why a pick failed, from the simulator's state: the judge's notes on each executed grasp.

While the hand descends, closes, lifts and carries the part, this samples what the simulator knows (see
`sim/contacts.py`): what the hand hit on the way down, the pad contacts at the close, where the part sits in
the jaw, how it moves in the hand, the pads' force and the finger width. When the pick is judged, `cause`
names why it failed. Judging only: the cell's decisions never read any of it.
"""

from __future__ import annotations

import math
import statistics

import numpy as np

from binpick.description.materials import material
from binpick.sim import contacts as sim

SAMPLE_S = 1 / 60  # 4 steps at the default 240 Hz
WIDTH_EVERY = 3  # width trace at one sample in three (20 Hz)
LOST_MM = 5.0  # a part that moved this far in the hand from where it closed is slipping
OFF_COM_MM = 15.0
EMBEDDED_MM = 2.0
WEAK_FRAC = 0.9  # pads pressing with less than this share of the commanded force grip weakly

# Failure causes, in the order they are tested; each names where in the pick it went wrong.
CAUSES = (
    "approach hit the tote", "approach hit a neighbour", "approach hit the target", "approach blocked",
    "target pushed away", "closed beside the target",
    "part embedded in the tote", "closed on a neighbour", "two parts at once", "one pad on the part",
    "pinned under a neighbour", "outside the friction cone", "weak grip", "off the centre of mass",
    "slid out in the lift", "lost in the transfer",
    "released outside the destination", "bounced out of the destination", "collision reflex",
)  # fmt: skip


def pad_friction(cfg) -> float:
    """The pad-on-part friction coefficient (Bullet's product of the two factors)."""
    return material(cfg.robot.gripper.pad_material).friction * cfg.scene.part_friction()


class Forensics:
    def __init__(self, wc, clock):
        self.wc, self.clock = wc, clock
        cfg = wc.cfg
        self.cone_deg = math.degrees(math.atan(pad_friction(cfg)))
        self.force_n = cfg.robot.gripper.force_n
        self.stage: str | None = None
        self.released: int | None = None  # the body last let go over the destination
        self.notes: dict | None = None
        self._count = 0
        self._every = max(1, round(SAMPLE_S / wc.world.dt))
        self.wc.world.before_step.append(self._step)

    # ---- the attempt's moments, told by the cycle --------------------------------------------------
    def aim(self, target, grasp) -> dict:
        """The hand sets off for a grasp at a target (the object nearest the grasp point, or None)."""
        self.target = target.body if target is not None else None
        self.grasp_z = float(grasp.position[2])
        self.start_pose = None if self.target is None else self.wc.world.body_position(self.target)
        self.notes = {"hit": None, "widths_mm": []}
        self.stage = "approach"
        return self.notes

    def closed(self, held) -> None:
        """The fingers have closed (and, in force mode, are pressing); `held` is the judge's held object."""
        if self.notes is None:
            return
        if held is not None and self.target != held.body:
            self.notes["aimed_at_neighbour"] = self.target is not None
            self.target = held.body
        n = self.notes
        n["closed_s"] = round(self.clock.now_s, 4)
        n.update(sim.closed(self.wc, self.target))
        if self.start_pose is not None:
            n["target_pushed_mm"] = round(float(np.linalg.norm(self.wc.world.body_position(self.target) -
                                                              self.start_pose)) * 1000, 1)  # fmt: skip
        self._in_hand = sim.body_in_tcp(self.wc, self.target) if self.target is not None else None
        self._lift_forces: list[float] = []
        n.update(lift_slip_mm=0.0, transfer_slip_mm=0.0, lost_in=None, lost_above_grasp_mm=None)
        self.stage = "lift"

    def reflex(self, stage: str) -> None:
        """The collision reflex has just stopped the arm: what the hand pressed on, and what pinned the part."""
        if self.notes is None:
            return
        at = {"stage": stage, "contacts": sim.hand_contacts(self.wc, self.target)}
        if self.target is not None:
            at.update(sim.pinned(self.wc, self.target))
            at["above_grasp_mm"] = round((float(self.wc.robot.tcp_pose()[0][2]) - self.grasp_z) * 1000, 1)
            at["width_mm"] = round(self.wc.robot.gripper_width() * 1000, 1)
        self.notes["at_reflex"] = at

    def lifted(self) -> None:
        if self.stage == "lift":
            self._finish_lift()
            self.stage = "transfer"

    def releasing(self) -> None:
        """The fingers start to open over the destination."""
        if self.notes is None:
            return
        if self.stage == "lift":
            self._finish_lift()
        if self.target is not None and "holds" in self.notes:
            at = self.wc.world.body_position(self.target)
            self.notes["released_over_destination"] = bool(self.wc.destination.contains(at, above_rim_m=1.0))
        self.released = self.target
        self.stage = None

    def end(self) -> dict | None:
        """The attempt is over: its notes, and no more sampling."""
        if self.stage == "lift":
            self._finish_lift()
        self.stage = None
        notes, self.notes = self.notes, None
        return notes

    # ---- sampling ----------------------------------------------------------------------------------
    def _step(self) -> None:
        if self.stage is None:
            return
        self._count += 1
        if self._count % self._every:
            return
        n = self.notes
        if self.stage == "approach":
            if n["hit"] is None:
                n["hit"] = sim.first_hit(self.wc, self.target, self.grasp_z)
            return
        if self._count % (self._every * WIDTH_EVERY) == 0:
            n["widths_mm"].append(round(self.wc.robot.gripper_width() * 1000, 1))
        if self.target is None or self._in_hand is None:
            return
        dist_m = sim.slip_m(self._in_hand, sim.body_in_tcp(self.wc, self.target))
        key = "lift_slip_mm" if self.stage == "lift" else "transfer_slip_mm"
        n[key] = max(n[key], round(dist_m * 1000, 1))
        forces = sim.pad_forces(self.wc, self.target)
        if self.stage == "lift":
            self._lift_forces.append(min(forces))
        if n["lost_in"] is None and (dist_m * 1000 > LOST_MM or min(forces) <= 0.0):
            n["lost_in"] = self.stage
            n["lost_above_grasp_mm"] = round((float(self.wc.robot.tcp_pose()[0][2]) - self.grasp_z) * 1000, 1)

    def _finish_lift(self) -> None:
        if self.notes is not None and "holds" in self.notes:
            forces = self._lift_forces
            self.notes["lift_force_n"] = round(statistics.median(forces), 1) if forces else None


def grip_force_n(notes: dict) -> float | None:
    """The weaker pad's force at the close."""
    forces = [f["force_n"] for f in notes.get("fingers", [])]
    return min(forces) if forces else None


def worst_cone_deg(notes: dict) -> float | None:
    angles = [f["cone_deg"] for f in notes.get("fingers", []) if f["cone_deg"] is not None]
    return max(angles) if angles else None


def cause(reason: str | None, notes: dict | None, cone_deg: float, force_n: float) -> str | None:
    """Why an executed pick failed, first that holds (see CAUSES); None for a delivered one."""
    if reason is None or notes is None:
        return None
    hit = notes.get("hit")
    if reason == "reflex":
        return "collision reflex"
    if reason == "collision":
        what = {"tote": "the tote", "neighbour": "a neighbour", "target": "the target"}
        return f"approach hit {what[hit['what']]}" if hit else "approach blocked"
    holds = notes.get("holds")
    if reason == "empty_grasp":
        return "target pushed away" if (notes.get("target_pushed_mm") or 0.0) > 10.0 else "closed beside the target"
    if reason == "missed_destination":
        if notes.get("released_over_destination") is False:
            return "released outside the destination"
        return "bounced out of the destination"
    if (notes.get("embedded_mm") or 0.0) > EMBEDDED_MM:
        return "part embedded in the tote"
    by_hold = {"neighbour": "closed on a neighbour", "two": "two parts at once", "one pad": "one pad on the part"}
    if holds in by_hold:
        return by_hold[holds]
    if notes.get("under_neighbour"):
        return "pinned under a neighbour"
    cone = worst_cone_deg(notes)
    if cone is not None and cone > cone_deg:
        return "outside the friction cone"
    grip = grip_force_n(notes)
    if grip is not None and grip < WEAK_FRAC * force_n:
        return "weak grip"
    if abs(notes.get("com_across_mm") or 0.0) > OFF_COM_MM:
        return "off the centre of mass"
    return "lost in the transfer" if notes.get("lost_in") == "transfer" else "slid out in the lift"
