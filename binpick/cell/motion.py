"""How the arm moves through a pick: speeds, legs, blending, picks per view."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pydantic import Field

from binpick.core.base_config import Strict
from binpick.planning.motion import Limits


class MotionConfig(Strict):
    speed_frac: float = Field(1.0, gt=0, le=1, description="Fraction of the velocity/acceleration/jerk limits.")
    approach_speed_frac: float = Field(
        0.5,
        gt=0,
        le=1,
        description="Speed fraction (of the joints' velocity, acceleration and jerk limits) for the moves near the "
        "pile: the descent from the pre-grasp to where its gentle leg starts, the retreat after a reflex and the "
        "recovery's moves. 0.5 since issue 49, chosen on 400-419 with lift_speed_frac 0.4 (docs/tuning.md).",
    )
    lift_speed_frac: float | None = Field(
        0.4,
        gt=0,
        le=1,
        description="The lift's own speed fraction: a held part slips out of the fingers under the lift's "
        "acceleration, while the descent and the recovery's moves carry nothing. null: approach_speed_frac.",
    )
    guard_force_n: float | None = Field(
        50.0,
        gt=0,
        le=500,
        description="The descent to the grasp is a guarded move: it stops and holds where the hand presses along its "
        "approach harder than this, read from the external force the Panda estimates (the signal its collision "
        "reflex reads). Half the reflex's 100 N contact threshold, under which the whole descent from the "
        "pre-grasp runs (as the drag's guard, recovery.push_guard_n). It was half the free-space 20 N: at 10 N the "
        "gentle descent stopped on a part's top and closed there (records/issue49/surface_contact_400-419.md). "
        "null: no guard.",
    )
    observe_height_m: float = Field(
        0.6, gt=0.1, le=1.0, description="Camera height above the source tote floor; at most 1 m (the Panda's reach)."
    )
    pregrasp_m: float = Field(
        0.10, gt=0, le=0.3, description="Stand-off along the approach axis before descending (at most 30 cm)."
    )
    carry_accel_frac: float = Field(
        1.0,
        gt=0,
        le=1,
        description="Fraction of the acceleration and jerk limits on the transfer to the release (the top speed "
        "unchanged): a part resting on the held one is not flung on when the arm brakes. 1: the fast limits.",
    )
    lift_m: float = Field(0.25, gt=0, le=0.5, description="Lift above the grasp before transfer (at most 50 cm).")
    lift_slow_m: float | None = Field(
        None,
        gt=0,
        le=0.25,
        description="The lift runs at the lift's limits (lift_speed_frac) only this far straight up out of the "
        "grasp, then on at the carry's limits to the lift's end, passing the point at speed: the pile is where parts "
        "slip (95 % of the slips on 400-419 within 8 cm of the grasp), and the carry already moves the part at those "
        "limits. null: the whole lift at the lift's limits. Not with blend, whose lift has its own legs.",
    )
    lift_inward_m: float = Field(
        0.08,
        ge=0,
        le=0.2,
        description="The lift ends this much nearer the source tote's centre than the grasp (never past the centre): "
        "a neighbour that rides up with the held part slides back into the pile, not over the wall it leaned on. "
        "0: straight up.",
    )
    release_height_m: float = Field(
        0.28,
        gt=0,
        le=0.6,
        description="TCP height above the destination floor at release; clears the rim with the object (at most 60 "
        "cm).",
    )
    release_clearance_m: float | None = Field(
        None,
        ge=0,
        le=0.2,
        description="Release lower: the TCP lets go this far above the destination's rim plus the height at which "
        "it grasped the part above the source floor (the most the part can hang below the fingers), never higher "
        "than release_height_m. null: always at release_height_m.",
    )
    straight_moves: bool = Field(
        False, description="Descend to the grasp and lift from it on straight lines (IK waypoints), not joint moves."
    )
    straight_lift: bool = Field(
        False,
        description="Lift from the grasp on a straight line (IK waypoints) while the descent stays as configured "
        "(gentle_contact's legs); straight_moves straightens both, and its straight descent skips the gentle leg.",
    )
    straight_speed_mps: float = Field(0.15, gt=0, le=1.0, description="TCP speed on a straight descent or lift.")
    release_spread: float = Field(
        1.0,
        ge=0,
        le=1.0,
        description="0: release over the destination's centre; above 0, cycle through nine spots spread over "
        "this share of its floor (8 cm inside the walls).",
    )
    max_plan_grasps: int = Field(8, ge=1, description="Ranked grasps tried by IK before the pick counts unreachable.")
    blend: bool = Field(
        False,
        description="Pass the pre-grasp and the lift's end at speed instead of stopping there: down to rest where "
        "the gentle descent starts (contact_from), the last leg as gentle_contact sets it, and out of the pile at the "
        "lift's limits for contact_m (docs/tuning.md).",
    )
    release_turn: bool = Field(
        False,
        description="Let the hand turn with the base joint on the way to the release when that makes the transfer and "
        "return quicker (a part lets go the same at any yaw); docs/tuning.md has its measurements.",
    )
    picks_per_view: int = Field(
        2,
        ge=1,
        le=10,
        description="Picks planned from one top view. Above 1, while the arm carries a part to the destination it "
        "plans the next pick from the same view, among grasps at least reuse_clearance_m from every grasp tried "
        "since, and returns straight to that pre-grasp, where a frame checks that the target is still there "
        "(else it looks from the observation pose as usual). Why 2: docs/tuning.md.",
    )
    reuse_clearance_m: float = Field(
        0.12,
        ge=0.0,
        le=1.0,
        description="How far (in the tote's plane) a grasp reused from an earlier view stays from every grasp "
        "tried since that view: the parts those picks disturbed lie within a part's length of them.",
    )
    descent_speed_mps: float = Field(0.4, gt=0, le=1.5, description="TCP speed down through the pre-grasp (blend).")
    contact_m: float = Field(
        0.08,
        gt=0,
        le=0.15,
        description="Distance above the grasp below which the hand moves at the gentle limits, both ways (blend); "
        "shorter is quicker and disturbs more parts.",
    )
    contact_speed_mps: float = Field(
        0.05,
        gt=0,
        le=0.5,
        description="The TCP's speed on the descent's last leg, from where contact_from puts the leg's start, with "
        "gentle_contact (blended or not).",
    )
    gentle_contact: bool = Field(
        True,
        description="The descent slows for its last leg (contact_from), at "
        "contact_speed_mps. Off: it runs at the slow limits (approach_speed_frac of the joints' limits) all the way "
        "down and meets the pile at 0.18-0.20 m/s, where a rigid contact gains 100 N in one 4 ms step and no "
        "guard stops the arm before its reflex (records/issue49/gentle_contact_400-409.md).",
    )
    contact_from: Literal["grasp", "surface"] = Field(
        "surface",
        description="Where gentle_contact's slow leg starts. grasp: contact_m above the grasp, stopping there. "
        "surface: contact_margin_m above the first surface the depth image shows under the hand (the checks' "
        "first_contact_m; contact_m above the grasp for a tilted grasp, at most contact_m), passed at the contact "
        "speed without a stop, the whole descent guarded. Chosen on 400-419 (records/issue49/"
        "surface_contact_400-419.md).",
    )
    rim_check: bool = Field(
        True,
        description="Check the fingers' sweep on the fast move to each pre-grasp against the source tote as "
        "installed; where it comes within 2 cm of a wall, go through a pose straight above the pre-grasp with the "
        "fingertips 2 cm over the rim (cell/rim.py). Off: the move is checked against nothing, and on 400-419 three "
        "such moves met the rim in 20 episodes, one in 20 piles of pile5 (records/issue49/rim_check_400-419.md).",
    )
    contact_margin_m: float = Field(
        0.02,
        ge=0.005,
        le=0.1,
        description="How far above the first surface the image shows the gentle leg starts (contact_from: "
        "surface): covers the image's error (the D435 model's about 1.3 mm at 0.6 m, its 1 mm calibration), the 3 mm "
        "height map and the hand's lag behind its reference at the slow limits.",
    )
    release_lead_s: float = Field(
        0.0,
        ge=0,
        le=0.5,
        description="Start opening the fingers this long before the arm stops over the destination (blend): quicker, "
        "and parts let go on the move can land outside it.",
    )
    ik_position_tol_m: float = Field(0.002, gt=0, le=0.02, description="IK's position tolerance (at most 2 cm).")
    ik_orientation_tol_rad: float = Field(
        0.02, gt=0, le=0.2, description="IK's orientation tolerance (at most 0.2 rad)."
    )


@dataclass(frozen=True)
class MotionLimits:
    """The cell's limits, computed once from the arm's and the motion section: the full limits (the physical
    bound), fast (free space), slow (the descent, and the moves near the pile), lift (out of the pile with the
    part) and carry (the transfer, a part in the fingers)."""

    full: Limits
    fast: Limits
    slow: Limits
    carry: Limits
    lift: Limits

    @classmethod
    def of(cls, robot, motion: MotionConfig) -> MotionLimits:
        full = Limits.of(robot)
        fast = full.scaled(motion.speed_frac)
        slow = full.scaled(motion.speed_frac * motion.approach_speed_frac)
        lift_frac = motion.approach_speed_frac if motion.lift_speed_frac is None else motion.lift_speed_frac
        lift = full.scaled(motion.speed_frac * lift_frac)
        return cls(full, fast, slow, fast.gentle(motion.carry_accel_frac), lift)
