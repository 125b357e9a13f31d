"""Typed, validated configuration. YAML files under configs/ fill these; unknown keys are an error."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from binpick.errors import BinpickError
from binpick.perception.configs import PROPOSER_CONFIGS, TAGS, GraspVDNConfig, PerceptionConfig, common_keys
from binpick.strict import Strict

ROOT = Path(__file__).resolve().parent.parent
CONFIG_DIR = ROOT / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "cell_default.yaml"

Vec3 = tuple[float, float, float]


class PhysicsConfig(Strict):
    timestep_s: float = Field(1 / 240, gt=0, le=0.01, description="Physics step. Smaller is stiffer and slower.")
    solver_iterations: int = Field(
        150,
        ge=1,
        le=500,
        description="Constraint solver iterations per step. At 50 a part squeezed against the tote floor sank "
        "into it (2-7 mm at 8 closes of seed 402; none at 150).",
    )
    sleeping: bool = Field(True, description="Let bodies at rest sleep; a touch wakes them.")
    hull_vertices_only: bool = Field(
        True, description="Build convex collision shapes from hull vertices only (same shape, fewer points)."
    )
    gravity_mps2: float = Field(-9.81, ge=-30.0, le=0.0, description="Along z; downwards, within a few g.")


class ToteConfig(Strict):
    """A tote's place and shape; the shape itself is binpick/tote.py."""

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
        from binpick.tote import ToteShape

        floor = min(ToteShape.of(self).floor)
        if floor < 0.05:
            raise ValueError(
                f"walls sloping {self.wall_slope_deg:g} degrees leave a floor {2 * floor * 100:.1f} cm wide; "
                "use a smaller slope, lower walls or a larger opening"
            )
        if self.corner_m + self.fillet_m > floor:
            raise ValueError("corner_m plus fillet_m must be less than half the floor's width")
        return self


class CameraConfig(Strict):
    width_px: int = Field(320, ge=32, le=1920)
    height_px: int = Field(240, ge=24, le=1080)
    hfov_deg: float = Field(55.0, gt=10, lt=120, description="RealSense D415 colour: about 55 x 43 degrees at 4:3.")
    near_m: float = Field(0.07, gt=0)
    far_m: float = Field(2.0, gt=0, le=100.0)
    depth_noise_m: float = Field(0.0, ge=0, description="Std of Gaussian depth noise, per pixel.")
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


class GripperConfig(Strict):
    max_width_m: float = Field(0.08, gt=0, le=0.08, description="Franka Hand stroke.")
    speed_mps: float = Field(0.1, gt=0, le=0.2, description="Opening-width speed; 50 mm/s per finger on the real hand.")
    force_n: float = Field(70.0, gt=0, le=140, description="Continuous grasp force of the Franka Hand.")
    finger_friction: float = Field(
        1.5,
        gt=0,
        description="Pad friction. Bullet multiplies coefficients: with objects at 0.8 the pad contact has mu = 1.2, "
        "in the range of rubber pads on plastic and cardboard.",
    )
    settle_s: float = Field(0.1, ge=0, le=5.0, description="Dwell after the fingers stop before lifting or leaving.")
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

    @property
    def extension_m(self) -> float:
        return self.fingertip_m if self.fingers == "long" else 0.0


class RobotConfig(Strict):
    urdf: str = Field("robots/franka_panda/panda_binpick.urdf", description="Relative to the repository, or absolute.")
    base_m: Vec3 = (0.0, 0.0, 0.0)
    arm_joints: list[str] = [f"panda_joint{i}" for i in range(1, 8)]
    finger_joints: list[str] = ["panda_finger_joint1", "panda_finger_joint2"]
    tcp_link: str = "panda_grasptarget"
    camera_link: str = "camera_optical"
    home_q: list[float] = [0.0, -0.6, 0.0, -2.3, 0.0, 1.7, 0.785]
    # libfranka limits
    max_velocity: list[float] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    max_acceleration: list[float] = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    max_jerk: list[float] = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
    max_effort_nm: list[float] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    settle_tolerance_rad: float = Field(
        0.01, gt=0, le=0.5, description="Tracking error accepted at the end of a motion."
    )
    gripper: GripperConfig = GripperConfig()

    @property
    def urdf_path(self) -> Path:
        path = ROOT / self.urdf  # an absolute urdf replaces ROOT
        if self.gripper.fingers == "long":
            from binpick.sim.fingers import long_fingers_urdf

            return long_fingers_urdf(path, self.gripper.fingertip_m)
        return path

    @model_validator(mode="after")
    def _lengths(self) -> RobotConfig:
        n = len(self.arm_joints)
        for name in ("home_q", "max_velocity", "max_acceleration", "max_jerk", "max_effort_nm"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"robot.{name} needs {n} values, one per arm joint")
        return self


class SceneConfig(Strict):
    objects: int = Field(30, ge=1, le=200, description="Objects dropped into the source tote.")
    object_set: str = Field("random", description="random, random_train, random_test, procedural, or a directory.")
    mass_kg: float = Field(0.1, gt=0, le=10.0)
    friction: float = Field(0.8, gt=0, le=10.0)
    scale: float = Field(1.0, gt=0, le=10.0, description="Extra scale on every object mesh.")
    drop_height_m: float = Field(
        0.05, ge=0, le=1.0, description="Gap above the pile at which each new object is released."
    )
    settle_s: float = Field(1.0, gt=0, le=60.0)
    fill_limit: float = Field(0.6, gt=0, le=1, description="Largest share of the tote volume the objects may take.")
    layout: Literal["pile", "packed"] = Field(
        "pile",
        description="pile: dropped at random poses into a heap; packed: stood upright, longest side vertical, side by "
        "side on the tote floor at random yaws, as in GIGA's packed scenes.",
    )


class RecoveryConfig(Strict):
    """What the cell does when a look finds nothing it can pick, as real cells do, rung by rung."""

    enabled: bool = Field(True, description="Recover instead of ending the episode at the first empty look.")
    rungs: list[Literal["fallback", "tilted", "drag", "closer_look", "disturb"]] = Field(
        ["fallback", "tilted", "drag", "disturb"],
        description="In order: fallback = the fallback proposers on the same image; tilted = grasps leaning "
        "away from the vertical on the same image, for parts against walls and in corners; drag = press the closed "
        "fingertips on a part at a wall or in a corner and slide it toward the centre, then look again; "
        "closer_look = look again from closer over each quarter of the tote; disturb = push the highest point of "
        "the pile with the closed fingers, then look again. Behind GraspVDN, [fallback, drag] is faster and clears "
        "less (README, the recovery ladder); the default also serves proposers without a fallback.",
    )
    close_height_m: float = Field(
        0.35, gt=0.15, le=1.0, description="Camera height above the tote floor, closer looks."
    )
    tilted_budget_s: float = Field(0.5, ge=0, le=10.0, description="Compute slot of the tilted proposer.")
    drag_m: float = Field(0.08, gt=0, le=0.3, description="How far a drag slides a part off its wall.")
    push_m: float = Field(0.08, gt=0, le=0.3, description="How far a disturbing push moves the fingers.")
    max_passes: int = Field(
        8, ge=1, le=20, description="Ladder passes in a row without a delivered pick before the cell is stuck."
    )
    moved_m: float = Field(0.005, gt=0, description="Height change of a 3 mm cell that counts as movement.")
    moved_area_m2: float = Field(
        4e-4, gt=0, description="Area that must change height for a push to count as having moved the pile."
    )


class ComputeConfig(Strict):
    """How measured compute (perception, planning) is charged to the cell clock."""

    clock: Literal["budget", "measured"] = Field(
        "budget",
        description="budget: charge the budgeted slot, so the same seed gives the same picks and cell time on "
        "every machine; compute that overruns it is reported (compute_overrun_s, mpph_with_overrun) and warned "
        "about. measured: charge the measured compute (MPPH then varies with the machine and its load).",
    )
    perception_budget_s: float | None = Field(
        None,
        ge=0,
        le=10.0,
        description="Slot charged per perception call in budget mode; unset takes the proposer's own "
        "(analytic 0.3 s: it measures ~0.2-0.26 s here; graspvdn 0.1 s).",
    )
    planning_budget_s: float = Field(
        0.2,
        ge=0,
        le=10.0,
        description="Slot charged per planned pick in budget mode; measured here over 1073 picks: median 3 ms, "
        "99th percentile 61 ms, most 106 ms (IK over failing grasps). 0.1 s would do; the default stays 0.2 s so "
        "that the published seeds' picks stay as they were (a pile turns any change of timing into another episode).",
    )
    refine_budget_s: float = Field(
        0.1,
        ge=0,
        le=10.0,
        description="Slot charged per extra look for matching and re-solving IK, in budget mode; re-planning on "
        "a new target measures up to ~0.08 s here.",
    )


def perception_budget_s(cfg: Config, proposer=None) -> float:
    """The slot charged per perception call: the compute section's, else the proposer's own."""
    if cfg.compute.perception_budget_s is not None:
        return cfg.compute.perception_budget_s
    return cfg.perception.slot_s(proposer) + cfg.perception.rerank_slot_s()


class MotionConfig(Strict):
    speed_frac: float = Field(1.0, gt=0, le=1, description="Fraction of the velocity/acceleration/jerk limits.")
    approach_speed_frac: float = Field(
        0.3, gt=0, le=1, description="Speed fraction for the descent and lift; gentler lifts lose fewer objects."
    )
    guard_force_n: float | None = Field(
        40.0,
        gt=0,
        le=500,
        description="The descent to the grasp is a guarded move: it stops and holds where the hand presses along its "
        "approach harder than this, as the Panda's contact reflex does (sensed through its joint torques; the "
        "estimate reads up to about 20 N in free descents). null: no guard, the motors push on.",
    )
    observe_height_m: float = Field(0.6, gt=0.1, description="Camera height above the source tote floor.")
    pregrasp_m: float = Field(0.10, gt=0, description="Stand-off along the approach axis before descending.")
    carry_accel_frac: float = Field(
        1.0,
        gt=0,
        le=1,
        description="Fraction of the acceleration and jerk limits on the transfer to the release (the top speed "
        "unchanged): a part resting on the held one is not flung on when the arm brakes. 1: the fast limits.",
    )
    lift_m: float = Field(0.25, gt=0, description="Lift above the grasp before transfer.")
    lift_inward_m: float = Field(
        0.08,
        ge=0,
        le=0.2,
        description="The lift ends this much nearer the source tote's centre than the grasp (never past the centre): "
        "a neighbour that rides up with the held part slides back into the pile, not over the wall it leaned on. "
        "0: straight up.",
    )
    release_height_m: float = Field(
        0.28, gt=0, description="TCP height above the destination floor at release; clears the rim with the object."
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
        description="Pass the pre-grasp and the lift's end at speed instead of stopping there, at the gentle limits "
        "only within contact_m of the grasp. Off by default: on seeds 300-304 (with release_turn and a 0.1 s planning "
        "slot) it raised MPPH from 383 to 449 and success from 0.790 to 0.862 but cleared 0.880 of the parts, against "
        "0.927 for the default cycle (benchmarks/cycle.py).",
    )
    release_turn: bool = Field(
        False,
        description="Let the hand turn with the base joint on the way to the release when that makes the transfer and "
        "return quicker (a part lets go the same at any yaw). Off by default: on seeds 300-304, with a 0.1 s planning "
        "slot, it gave 0.750 success and 0.900 clearance at 378 MPPH against the default's 0.790, 0.927 and 383.",
    )
    picks_per_view: int = Field(
        2,
        ge=1,
        le=10,
        description="Picks planned from one top view. Above 1, while the arm carries a part to the destination it "
        "plans the next pick from the same view, among grasps at least reuse_clearance_m from every grasp tried "
        "since, and returns straight to that pre-grasp, where a frame checks that the target is still there "
        "(else it looks from the observation pose as usual). On the tuning seeds 400-404, while the cell still waited "
        "for released parts, 1 gave success 0.761, clearance 0.920, 380 MPPH; 2 gave 0.835, 0.947, 441; 3 gave 0.770, "
        "0.913, 464. Without the wait, 1 gave 0.787, 0.913, 400 and 2 gave 0.778, 0.913, 371: five seeds do not "
        "separate them; the ideal cycle is 14% quicker with 2.",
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
        description="Distance above the grasp below which the hand moves at the gentle limits, both ways (blend). "
        "On the tuning seeds 400-404, 3 cm cleared 0.887 of the parts and 8 cm 0.900 (no blend: 0.907).",
    )
    contact_speed_mps: float = Field(
        0.05, gt=0, le=0.5, description="TCP speed at contact_m above the grasp, down and up (blend)."
    )
    release_lead_s: float = Field(
        0.0,
        ge=0,
        le=0.5,
        description="Start opening the fingers this long before the arm stops over the destination (blend). 0.08 s "
        "let 13 of 160 parts on seeds 300-304 land outside the destination, against none at 0.",
    )
    ik_position_tol_m: float = 0.002
    ik_orientation_tol_rad: float = 0.02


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
    use: list[Literal["between", "depth", "walls", "camera", "fingers", "palm", "cone"]] = Field(
        default_factory=lambda: ["between", "depth", "walls", "camera"],
        description="The checks that drop a grasp in mode drop (mode note notes them all): between (part between "
        "the pads), depth (overlap), walls (the palm's footprint against the tote's walls), camera (the wrist "
        "camera's side, or the hand turns), fingers and palm (their footprints against the pile), cone (sides "
        "inside the friction cone). Chosen on seeds 400-406 in mode note: of the executed grasps each flagged, "
        "walls 20 (45% delivered), palm 87 (80%), fingers 59 (93%), cone 125 (90%), against 86% over all "
        "(docs/forensics.md).",
    )


class HoldConfig(Strict):
    """Sensing the hold in the lift by the finger width, and grasping again where the part slips (cell/hold.py)."""

    enabled: bool = Field(True, description="Watch the width in the lift and re-grasp once where it falls.")
    slip_width_m: float = Field(0.003, gt=0, le=0.04, description="A fall of the width this large is a slip.")
    sense_m: float = Field(0.03, gt=0, le=0.25, description="How far above the grasp the lift is watched.")
    deeper_m: float = Field(
        0.005, ge=0, le=0.03, description="The re-grasp goes this much deeper along the approach than the first."
    )


class EpisodeConfig(Strict):
    max_attempts_per_spot: int = Field(
        3, ge=1, description="Failed grasps within avoid_radius_m of a spot before the spot is left alone."
    )
    max_consecutive_failures: int = Field(
        5,
        ge=1,
        description="Failed picks in a row that end the episode when recovery is off (with recovery on, "
        "failed spots are remembered and the ladder decides when the cell is stuck).",
    )
    time_budget_s: float = Field(3600.0, gt=0, description="Simulated cell time at which the episode stops.")
    rest_timeout_s: float = Field(1.5, gt=0, le=60.0, description="Longest wait for a released object to come to rest.")
    avoid_radius_m: float = Field(
        0.025, ge=0, description="Skip proposals this close to a failed grasp while the depth image there is unchanged."
    )


class Config(Strict):
    seed: int = Field(0, ge=0, lt=2**32, description="Seeds the pile, planning and camera noise.")
    physics: PhysicsConfig = PhysicsConfig()
    robot: RobotConfig = RobotConfig()
    camera: CameraConfig = CameraConfig()
    # The cell an integrator would build for a parallel gripper (issue 23; chosen on seeds 400-411, README):
    # walls sloping 15 degrees from a 0.40 x 0.30 m floor to a 0.48 x 0.38 m rim (it holds the 30 parts of
    # every seed 0-499 that the straight 0.44 x 0.34 m tote holds), 6 cm corner inserts, and a destination as
    # large as the straight tote, since a 30-part pile tops a 0.40 x 0.28 m one. The cell before is
    # `benchmarks/tote_shapes.py`'s "straight".
    source: ToteConfig = ToteConfig(
        center_m=(0.52, 0.0, 0.0), inner_size_m=(0.48, 0.38, 0.15), wall_slope_deg=15, corner_m=0.06
    )
    destination: ToteConfig = ToteConfig(center_m=(0.30, 0.45, 0.0), inner_size_m=(0.44, 0.34, 0.15))
    scene: SceneConfig = SceneConfig()
    perception: PerceptionConfig = GraspVDNConfig()
    checks: GraspCheckConfig = GraspCheckConfig()
    hold: HoldConfig = HoldConfig()
    compute: ComputeConfig = ComputeConfig()
    motion: MotionConfig = MotionConfig()
    episode: EpisodeConfig = EpisodeConfig()
    recovery: RecoveryConfig = RecoveryConfig()


def _format_error(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = [str(p) for p in first["loc"]]
    proposer = None
    if loc[:1] == ["perception"] and len(loc) > 1 and loc[1] in TAGS:
        proposer = loc.pop(1)  # the union's tag, not a key the user wrote
    where = ".".join(loc) or "(top level)"
    if first["type"] == "extra_forbidden":
        if proposer is not None:
            return f"{source}: the {proposer} proposer has no option '{where}'"
        return f"{source}: unknown config key '{where}'"
    if first["type"] == "union_tag_invalid":
        tag = first.get("ctx", {}).get("tag")
        return f"{source}: unknown proposer '{tag}'; choose one of: {', '.join(PROPOSER_CONFIGS)}"
    return f"{source}: {where}: {first['msg'].removeprefix('Value error, ')}"


MAX_VALUES = 100_000  # a config holds a few hundred; YAML aliases that nest each other expand without end


def _bounded(data, source: str):
    """`data` if it expands to few enough values: aliases share their nodes, but a dump or a plugin's walk
    over them does not (nine aliases of nine expand to 9**9 values)."""
    stack, seen = [data], 0
    while stack:
        node = stack.pop()
        seen += 1
        if seen > MAX_VALUES:
            raise BinpickError(
                f"{source}: expands to over {MAX_VALUES:,} values (YAML aliases nested in each other?); "
                "write the values out"
            )
        if isinstance(node, dict):
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return data


def _parse_value(text: str, source: str = "--set"):
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return _bounded(value, f"{source} {text[:40]!r}")


def apply_override(data: dict, dotted: str) -> None:
    """Set `a.b.c=value` in a nested dict; the value is parsed as YAML (so 0.5, true, [1,2] work)."""
    if "=" not in dotted:
        raise BinpickError(f"--set expects key=value, got '{dotted}'")
    key, value = dotted.split("=", 1)
    set_path(data, key.strip(), _parse_value(value))


def parse_options(items) -> dict:
    """KEY=VALUE pairs (values parsed as YAML) as keyword options."""
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.isidentifier():
            raise BinpickError(f"--option '{item}': expected KEY=VALUE with KEY a Python name")
        out[key] = _parse_value(value, "--option")
    return out


def set_path(data: dict, key: str, value) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise BinpickError(f"config key {key}: '{part}' is not a config section")
    node[parts[-1]] = value


def _merge(base: dict, update: dict) -> dict:
    out = dict(base)
    for k, v in update.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def load_config(path: str | Path | None = None, overrides: list[str] = (), fields: dict | None = None) -> Config:
    """Load YAML (default configs/cell_default.yaml), apply `--set` overrides, then dotted `fields`."""
    return load_yaml_model(Config, Path(path) if path else DEFAULT_CONFIG, overrides, fields)


def _config_defaults() -> dict:
    # Only the keys every proposer shares: the chosen proposer's class supplies its own defaults.
    data = Config().model_dump(mode="json")
    data["perception"] = {k: v for k, v in data["perception"].items() if k in common_keys()}
    return data


def load_yaml_model(cls: type[BaseModel], path: Path, overrides=(), fields: dict | None = None):
    """A typed config from defaults <- YAML <- `--set key=value` <- dotted CLI fields; one-line errors."""
    if not path.is_file():
        raise BinpickError(f"config file not found: {path}")
    try:
        data = _bounded(yaml.safe_load(path.read_text()) or {}, str(path))
    except yaml.YAMLError as exc:
        raise BinpickError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise BinpickError(f"{path}: expected a mapping of config sections at the top level")
    defaults = _config_defaults() if cls is Config else cls().model_dump(mode="json")
    data = _merge(defaults, data)  # partial sections keep their defaults
    for item in overrides:
        apply_override(data, item)
    for dotted, value in (fields or {}).items():
        if value is not None:
            set_path(data, dotted, value)
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        source = f"{path} with --set overrides" if overrides else str(path)
        raise BinpickError(_format_error(exc, source)) from None
