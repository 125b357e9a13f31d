"""The physical cell's typed configs: physics, totes, the camera, the gripper and the arm."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from binpick.core.base_config import Strict
from binpick.core.paths import asset
from binpick.description.materials import known_material, pair_friction

Vec3 = tuple[float, float, float]
# The highest collision threshold the config accepts. libfranka documents no upper bound; the highest any library
# we know sets is frankapy's 120 N, and the Panda's rated payload is 3 kg. Past 200 N the reflex no longer guards
# anything a cell would want guarded, so a larger figure is taken as a typing error.
FORCE_SENSING_MAX_N = 200.0


class PhysicsConfig(Strict):
    timestep_s: float = Field(1 / 240, gt=0, le=0.01, description="Physics step. Smaller is stiffer and slower.")
    solver_iterations: int = Field(
        150,
        ge=1,
        le=500,
        description="Constraint solver iterations per step while the pile forms and while the arm presses on "
        "something. At 50 a part squeezed against the tote floor sank into it (docs/cell.md).",
    )
    free_solver_iterations: int | None = Field(
        50,
        ge=1,
        le=500,
        description="Solver iterations, once the pile is built, while the arm presses on nothing: it touches "
        "no tote, floor, or part that touches anything besides the arm (free space, a part held clear, piles "
        "settling). null: always solver_iterations (docs/speed.md).",
    )
    press_solver_iterations: int | None = Field(
        None,
        ge=1,
        le=500,
        description="Solver iterations, once the pile is built, while the arm presses on something; null: "
        "solver_iterations, the count the pile forms at. A speed lever of issue 47 that failed its agreement with "
        "the full model (75: 1.21x faster, half the reflex trips gone, docs/speed.md): leave it null for figures.",
    )
    solver_residual: float | None = Field(
        None,
        gt=0,
        le=1.0,
        description="Once the pile is built, stop the solver's iterations early when the squared velocity "
        "corrections of an iteration sum below this (m^2/s^2, Bullet's solverResidualThreshold); null: pybullet's "
        "1e-7, which the cell's steps never reach, so every step runs its full count. A speed lever of issue 47 "
        "(docs/speed.md).",
    )
    sleeping: bool = Field(True, description="Let bodies at rest sleep; a touch wakes them.")
    rest_check_s: float = Field(
        0.1,
        ge=0.01,
        le=2.0,
        description="How often the rest check runs: a body below its speed thresholds at two checks in a row is put "
        "to sleep (Bullet's own wait is 2 s). 0.05 agreed with the full model alone but not beside rigid_parts: "
        "MPPH 443 against 487 [450, 523], recovery 23 s an episode longer (issue 47, docs/speed.md).",
    )
    rigid_parts: bool = Field(
        True,
        description="Spawn the parts as Bullet rigid bodies (maximal coordinates) instead of one-link multibodies: "
        "the same rigid-body dynamics, the same solver iterations, cheaper rows and collision checks. Agrees with "
        "the full model on 400-419 (issue 47, docs/speed.md); false: the full model's multibodies.",
    )
    rigid_totes: bool = Field(
        True,
        description="Build the totes as static rigid bodies (one per 16 boxes) instead of fixed multibodies: the "
        "same boxes, friction and restitution. With fixed_sleep, agrees with the full model on 400-419 (issue 47, "
        "docs/speed.md); false: fixed multibodies.",
    )
    fixed_sleep: bool = Field(
        True,
        description="Let the totes and the floor sleep, so that Bullet skips the contacts of parts asleep on them "
        "(pybullet leaves a fixed multibody awake); a part that moves is awake and collides as before. Agrees with "
        "the full model on 400-419 (issue 47, docs/speed.md).",
    )
    hull_vertices_only: bool = Field(
        True, description="Build convex collision shapes from hull vertices only (same shape, fewer points)."
    )
    gravity_mps2: float = Field(
        -9.81,
        ge=-9.84,
        le=-9.76,
        description="Along z, downwards: Earth's, which is 9.78 m/s^2 at the equator and 9.83 at the poles. A cell "
        "elsewhere is no cell that picks: under less, parts float and never settle into a pile.",
    )


MIN_FLOOR_M = 0.10  # the narrowest floor a tote may have: the open hand's 8 cm and a part between the fingers


class ToteConfig(Strict):
    """A tote's place and shape; the shape itself is binpick/description/tote.py."""

    center_m: Vec3 = Field(description="Centre of the tote floor in the robot base frame.")
    inner_size_m: Vec3 = Field(description="Inner length and width at the rim, and the wall height.")
    wall_m: float = Field(0.01, gt=0, le=0.1)
    wall_slope_deg: float = Field(
        0.0,
        ge=0,
        le=30,
        description="Walls lean out from the floor by this angle from vertical: the floor is "
        "smaller than the rim's opening by height x tan(slope) on each side.",
    )
    corner_m: float = Field(
        0.0,
        ge=0,
        le=0.15,
        description="45-degree inserts across the corners, meeting the walls this far from "
        "each corner (floor and rim alike); 0: none.",
    )
    fillet_m: float = Field(
        0.0,
        ge=0,
        le=0.08,
        description="A 45-degree plate along the foot of each wall, this wide on the floor; 0: none.",
    )

    @field_validator("inner_size_m")
    @classmethod
    def _positive(cls, v: Vec3) -> Vec3:
        if min(v) <= 0 or max(v) > 2.0:
            raise ValueError("tote sizes must be positive and at most 2 m")
        return v

    @model_validator(mode="after")
    def _fits(self) -> ToteConfig:
        from binpick.description.tote import ToteShape

        floor = min(ToteShape.of(self).floor)
        if floor < MIN_FLOOR_M / 2:
            rim = min(self.inner_size_m[:2])
            slope = 2 * self.inner_size_m[2] * math.tan(math.radians(self.wall_slope_deg))
            sloping = f"walls sloping {self.wall_slope_deg:g} degrees"
            why = f" (the rim's {rim * 100:.1f} cm less {slope * 100:.1f} cm for {sloping})" if slope > 0 else ""
            fix = "a larger opening" + (", lower walls or a smaller slope" if slope > 0 else "")
            raise ValueError(f"the tote's floor is {2 * floor * 100:.1f} cm wide{why}; it must be at least "
                             f"{MIN_FLOOR_M * 100:.0f} cm: use {fix}")  # fmt: skip
        if self.corner_m + self.fillet_m > floor:
            raise ValueError("corner_m plus fillet_m must be less than half the floor's width")
        return self


class DepthSensorConfig(Strict):
    """The depth sensor behind the wrist camera's depth image. d435: an Intel RealSense D435 (active IR stereo)
    as its datasheet and Intel's tuning white paper give it (docs/fidelity.md): axial noise that grows with
    distance squared, holes where one imager cannot see what the other sees and on grazing or dark surfaces,
    millimetre depth units, and a hand-eye calibration error drawn per episode. ideal: exact depth."""

    model: Literal["d435", "ideal"] = Field("d435", description="d435: the modelled sensor; ideal: exact depth.")
    baseline_m: float = Field(0.050, gt=0, le=0.2, description="Stereo baseline: D435 datasheet, 50 mm.")
    depth_width_px: int = Field(
        848, ge=64, le=1280, description="Depth stream width (848x480: Intel's best-depth mode)."
    )
    depth_hfov_deg: float = Field(87.0, gt=10, lt=120, description="Depth field of view, horizontal: 87 degrees.")
    subpixel: float = Field(
        0.08,
        ge=0,
        le=1.0,
        description="Disparity RMS error in pixels: Intel's tuning paper gives 0.08 typical (0.05-0.1). "
        "Depth RMS = distance^2 x subpixel / (focal px x baseline).",
    )
    max_disparity_px: int = Field(
        126, ge=16, le=512, description="Disparity search range: sets the minimum range (about 18 cm at 848 px)."
    )
    depth_unit_m: float = Field(0.001, ge=0, le=0.01, description="Depth quantum: the SDK's default 1 mm units.")
    grazing_deg: float = Field(
        80.0, gt=45, le=90, description="No depth where the surface is seen at more than this angle from its normal."
    )
    dark_below: float = Field(
        0.06,
        ge=0,
        le=0.5,
        description="No depth on surfaces darker than this (linear grey 0-1): too little of the IR pattern returns.",
    )
    fill_holes: bool = Field(
        True,
        description="The SDK's hole-filling post-process, farthest-of-neighbours: holes take the farther valid "
        "depth beside them along the row, then the column. Off: holes stay NaN.",
    )
    calibration_mm: float = Field(
        1.0, ge=0, le=20, description="Hand-eye calibration error: std per axis of the camera's offset, per episode."
    )
    calibration_deg: float = Field(
        0.2, ge=0, le=5, description="Hand-eye calibration error: std per axis of the camera's tilt, per episode."
    )

    @property
    def focal_px(self) -> float:
        return self.depth_width_px / (2 * math.tan(math.radians(self.depth_hfov_deg) / 2))

    @property
    def min_range_m(self) -> float:
        return self.focal_px * self.baseline_m / self.max_disparity_px


class CameraConfig(Strict):
    width_px: int = Field(320, ge=32, le=1920)
    height_px: int = Field(240, ge=24, le=1080)
    hfov_deg: float = Field(
        55.0,
        gt=10,
        lt=120,
        description="The image's field of view: the D435's depth aligned to its colour stream, cropped to 55 x 43 "
        "degrees "
        "at 4:3 around the tote.",
    )
    near_m: float = Field(
        0.07,
        ge=0.01,
        le=0.5,
        description="The renderer's near clip plane. The depth buffer resolves depth over far_m / near_m: below 1 cm "
        "it collapses and the camera sees nothing.",
    )
    far_m: float = Field(2.0, gt=0, le=100.0)
    depth_noise_m: float = Field(
        0.0, ge=0, le=0.05, description="Extra Gaussian depth noise per pixel, on top of the sensor model's."
    )
    sensor: DepthSensorConfig = Field(default_factory=DepthSensorConfig)
    frame_latency_s: float = Field(
        1 / 30, ge=0, le=1.0, description="Exposure + transfer of one frame, paid as a wait."
    )
    exposure_s: float = Field(
        0.008,
        ge=0,
        le=0.05,
        description="Shutter time. A frame taken on the move integrates the scene over it: motion blur.",
    )

    @model_validator(mode="after")
    def _clip_planes(self) -> CameraConfig:
        if self.near_m >= self.far_m:
            raise ValueError(f"near_m ({self.near_m}) must be less than far_m ({self.far_m})")
        return self

    @property
    def fx_px(self) -> float:
        return self.width_px / (2 * math.tan(math.radians(self.hfov_deg) / 2))


# The grasp force, chosen as an integrator sizes a friction grip (issue 45): Schunk's gripping-force rule for a
# force-fit grip, F = m (g + a) S / (mu n), for the heaviest part the cell is built for (220 g), the Panda's
# Cartesian acceleration limit (libfranka: 13 m/s^2 in translation), a safety factor S = 2 and n = 2 rubber pads
# on ABS (description/materials.py: mu = sqrt(2.0 * 0.675) = 1.16). That is 4.3 N, below the least a Franka Hand's
# grasp() applies (30 N), so the hand's least it is. 70 N, the continuous rating, is twice what any part needs and
# presses a part pinned under one finger with 140 N, past the reflex's contact threshold.
HEAVIEST_PART_KG = 0.22
CARTESIAN_ACCEL_MPS2 = 13.0
GRIP_SAFETY = 2.0
HAND_LEAST_GRASP_N = 30.0


def grasp_force_rule_n(mass_kg: float, accel_mps2: float, friction: float, safety: float, pads: int = 2) -> float:
    """Schunk's force-fit rule: the squeeze whose friction holds the part through the carry's acceleration."""
    return mass_kg * (9.81 + accel_mps2) * safety / (friction * pads)


def default_grasp_force_n() -> float:
    mu = pair_friction("rubber_pad", "abs")
    return max(HAND_LEAST_GRASP_N, grasp_force_rule_n(HEAVIEST_PART_KG, CARTESIAN_ACCEL_MPS2, mu, GRIP_SAFETY))


# The pads' compliance (issue 45): a rubber pad is a spring k = E A / t over the patch a part's face presses on.
# Shore 60A is E = 3.6 MPa by Gent's relation (2-6 MPa in the tables), the patch is the stock pad's 18 x 20 mm, the
# pad 2 mm thick: 6.5e5 N/m, where Bullet's rigid default is far stiffer and its own Panda example uses 3e4.
PAD_SHORE_A = 60.0
PAD_PATCH_M2 = 0.018 * 0.020
PAD_THICK_M = 0.002
PAD_DAMPING_RATIO = 0.5  # rubber's own loss is lower (tan delta ~0.1); the pad is glued on a stiff bar: damped well


def shore_a_modulus_pa(shore_a: float) -> float:
    """Young's modulus of a rubber from its Shore A hardness (Gent 1958)."""
    return 0.0981e6 * (56 + 7.62336 * shore_a) / (0.137505 * (254 - 2.54 * shore_a))


def pad_stiffness_n_m() -> float:
    return shore_a_modulus_pa(PAD_SHORE_A) * PAD_PATCH_M2 / PAD_THICK_M


def pad_damping_n_s_m() -> float:
    """Damping ratio PAD_DAMPING_RATIO for the heaviest part on the pad's spring."""
    return 2 * PAD_DAMPING_RATIO * math.sqrt(pad_stiffness_n_m() * HEAVIEST_PART_KG)


class GripperConfig(Strict):
    max_width_m: float = Field(0.08, gt=0, le=0.08, description="Franka Hand stroke.")
    speed_mps: float = Field(0.1, gt=0, le=0.2, description="Opening-width speed; 50 mm/s per finger on the real hand.")
    force_n: float = Field(
        default_factory=default_grasp_force_n,
        ge=HAND_LEAST_GRASP_N,
        le=140,
        description="Grasp force, per finger: 30 N, the least the Franka Hand's grasp() applies, since the friction "
        "a 220 g part needs through the carry is 4.3 N (Schunk's rule with S = 2: this file). 70 N is the "
        "hand's continuous rating, 140 N its peak.",
    )
    pad_material: str = Field("rubber_pad", description="The fingertip pads' material (description/materials.py).")
    pad_stiffness_n_m: float | None = Field(
        default_factory=pad_stiffness_n_m,
        gt=0,
        le=1e8,
        description="The pads' contact stiffness: a Shore 60A pad 2 mm thick over an 18 x 20 mm patch (E A / t, "
        "description/hardware.py). null: Bullet's rigid contact (the cell before issue 45).",
    )
    pad_damping_n_s_m: float = Field(
        default_factory=pad_damping_n_s_m,
        gt=0,
        le=1e6,
        description="The pads' contact damping, with pad_stiffness_n_m: half of critical for a 220 g part.",
    )
    finger_material: str = Field(
        "aluminium", description="The fingers' and their bars' material, where a part meets them off the pads."
    )
    settle_s: float = Field(0.1, ge=0, le=5.0, description="Dwell after the fingers stop before lifting or leaving.")

    @field_validator("pad_material", "finger_material")
    @classmethod
    def _material(cls, v: str) -> str:
        return known_material(v)

    grasp: Literal["force", "position"] = Field(
        "force",
        description="force: once the closing fingers stall on a part they press it with force_n and keep pressing "
        "through the lift and transfer, as the Franka Hand's grasp() does. position: the fingers stay on their "
        "position motors (the cell before issue 22: about half of force_n reaches the part at 50 solver iterations).",
    )
    fingers: Literal["franka", "long"] = Field(
        "long",
        description="franka: the stock fingers. long: each with an aluminium bar (20 x 10 mm, 2.7 g a cm) that "
        "carries the pad fingertip_m further from the palm (binpick/sim/fingers.py).",
    )
    fingertip_m: float = Field(0.04, gt=0, le=0.1, description="How much longer the long fingers are.")
    pads: Literal["face", "tip"] = Field(
        "face",
        description="Long fingers: face = rubber over each bar's whole inner face (20 mm across, the bar's height), "
        "as an integrator pads long fingers, so a part gripped deep still meets rubber; tip = the stock 18 x 20 mm "
        "pad at the bar's end, the bar above it bare aluminium (the cell before issue 45).",
    )

    @property
    def extension_m(self) -> float:
        return self.fingertip_m if self.fingers == "long" else 0.0


class ReflexConfig(Strict):
    """The Panda's collision reflex: it stops itself where the external force on the hand passes a threshold
    (libfranka's setCollisionBehavior), and the cell must clear the error before it moves again.

    Two thresholds, set the way cells built with libfranka set them (issue 45): its examples, the franka_ros
    yaml and polymetis use 20 N, so free space keeps that; libraries built for contact work raise it (frankx,
    franky 30 N; crisp 40 N; deoxys 100 N; frankapy 120 N) and Franka's staff advise 100 N where a task touches
    things (libfranka #110, franka_ros #254), so the contact phase (the descent's last leg from the pre-grasp,
    the close, the lift out of the pile, the ladder's pushes and drags) uses 100 N. libfranka takes a new
    setting only between motions, so the cell switches with the arm at rest, and pays `switch_s` each time."""

    enabled: bool = Field(True, description="Model the reflex during pick attempts; off: the motors push on.")
    free_n: float = Field(
        20.0,
        gt=0,
        le=FORCE_SENSING_MAX_N,
        description="Upper Cartesian force threshold, per axis, in free space (the approach to the pre-grasp, the "
        "carry, the return): libfranka's examples set 20 N (x, y, z).",
    )
    contact_n: float = Field(
        100.0,
        gt=0,
        le=FORCE_SENSING_MAX_N,
        description="Upper Cartesian force threshold, per axis, in the contact phase (from the pre-grasp down, the "
        "close, the lift to its end, the ladder's pushes and drags): 100 N, as Franka's staff advise for tasks "
        "that touch things.",
    )
    switch_s: float = Field(
        0.05,
        ge=0,
        le=5.0,
        description="Changing the thresholds with the arm at rest: end the motion, setCollisionBehavior, start the "
        "next one. A model figure (no datasheet gives one): a command round trip and a control-loop restart.",
    )
    hold_s: float = Field(
        0.008,
        ge=0,
        le=0.1,
        description="The force must stay above the threshold this long: a rigid contact's one-step spike is not a "
        "collision (the Panda filters its estimate too).",
    )
    recovery_s: float = Field(
        1.5,
        ge=0,
        le=30,
        description="Clearing the reflex (libfranka's automaticErrorRecovery) and restarting the control loop, "
        "charged as recovery: a model figure, no datasheet gives one.",
    )

    def threshold_n(self, phase: str) -> float:
        """The threshold of a phase: "free" or "contact"."""
        return self.contact_n if phase == "contact" else self.free_n


# libfranka's joint limits (Franka's robot and interface specifications, FCI docs): the most a Panda can do.
PANDA_LIMITS = {
    "max_velocity": (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61),
    "max_acceleration": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
    "max_jerk": (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
    "max_effort_nm": (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
}
PANDA_Q_RANGE = ((-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.0698), (-2.8973, 2.8973),
                 (-0.0175, 3.7525), (-2.8973, 2.8973))  # fmt: skip


class RobotConfig(Strict):
    urdf: str = Field(
        "robots/franka_panda/panda_binpick.urdf",
        description="A packaged robot (robots/...), a path relative to the working directory, or absolute.",
    )
    base_m: Vec3 = Field((0.0, 0.0, 0.0), description="The base in the world, within 10 m of its origin.")
    arm_joints: list[str] = [f"panda_joint{i}" for i in range(1, 8)]
    finger_joints: list[str] = Field(
        ["panda_finger_joint1", "panda_finger_joint2"], min_length=2, max_length=2, description="The hand's two."
    )
    tcp_link: str = "panda_grasptarget"
    camera_link: str = "camera_optical"
    home_q: list[float] = [0.0, -0.6, 0.0, -2.3, 0.0, 1.7, 0.785]
    # libfranka limits; lower ones are allowed (a slower cell), higher ones are not
    max_velocity: list[float] = list(PANDA_LIMITS["max_velocity"])
    max_acceleration: list[float] = list(PANDA_LIMITS["max_acceleration"])
    max_jerk: list[float] = list(PANDA_LIMITS["max_jerk"])
    max_effort_nm: list[float] = list(PANDA_LIMITS["max_effort_nm"])
    settle_tolerance_rad: float = Field(
        0.01, gt=0, le=0.5, description="Tracking error accepted at the end of a motion."
    )
    gripper: GripperConfig = GripperConfig()
    reflex: ReflexConfig = Field(default_factory=ReflexConfig)
    force_bias_n: float = Field(
        1.5,
        ge=0,
        le=10.0,
        description="The external force estimate's pose-dependent bias, per axis at most (franka_ros #404 reports "
        "1-2 N); it moves with the shoulder, elbow and wrist angles (sim/robot.py). 0: an exact estimate.",
    )

    @property
    def stock_urdf(self) -> Path:
        """The description as configured, before any finger extension (sim.fingers.robot_urdf writes that)."""
        return asset(self.urdf)

    @model_validator(mode="after")
    def _lengths(self) -> RobotConfig:
        n = len(self.arm_joints)
        for name in ("home_q", "max_velocity", "max_acceleration", "max_jerk", "max_effort_nm"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"robot.{name} needs {n} values, one per arm joint")
        if max(abs(x) for x in self.base_m) > 10.0 or not all(math.isfinite(x) for x in self.base_m):
            raise ValueError(f"robot.base_m {list(self.base_m)} must lie within 10 m of the world's origin")
        for name, most in PANDA_LIMITS.items():  # libfranka's: no Panda moves faster or pushes harder
            for i, (v, top) in enumerate(zip(getattr(self, name), most)):
                if not 0 < v <= top:
                    raise ValueError(f"robot.{name}[{i}] is {v:g}: it must be above 0 and at most the Panda's {top:g}")
        for i, (q, (lo, hi)) in enumerate(zip(self.home_q, PANDA_Q_RANGE)):
            if not lo <= q <= hi:
                raise ValueError(f"robot.home_q[{i}] is {q:g} rad, outside the joint's range [{lo}, {hi}]")
        return self
