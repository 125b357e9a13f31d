"""The report's schema: one episode's report.json, each pick in it, and each extra look of a pick.

runner builds the report through these models, and sweep and `binpick report` read episodes back
through them. report.schema.json beside this file is generated from `EpisodeReport`
(`python -m binpick.experiments.schema`), and a test keeps it current.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Literal, get_type_hints

from pydantic import BaseModel, ConfigDict, Field, create_model

from binpick.observe.metrics import (
    FAILURES,
    LOOKS,
    OUTCOMES,
    PHASES,
    REASONS,
    RECOVERIES,
    REFLEX_STAGES,
    PickEvent,
)

SCHEMA_PATH = Path(__file__).with_name("report.schema.json")
STOP_REASONS = (
    "source_empty", "looked_empty", "consecutive_failures", "time_budget", "no_grasp", "unreachable", "stuck",
    "interrupted", "terminated", "error",
)  # fmt: skip

Outcome = Literal[OUTCOMES]
Reason = Literal[REASONS]
Failure = Literal[FAILURES]
LookResult = Literal[LOOKS]
Phase = Literal[PHASES]
ReflexStage = Literal[REFLEX_STAGES]


class Record(BaseModel):
    model_config = ConfigDict(extra="forbid")


class GraspRecord(Record):
    """A grasp in the world frame: TCP position, approach (z) and opening (y) directions."""

    position_m: list[float] = Field(min_length=3, max_length=3)
    approach: list[float] = Field(min_length=3, max_length=3)
    opening: list[float] = Field(min_length=3, max_length=3)
    width_m: float = Field(ge=0)
    score: float
    pixel: list[float] = Field(min_length=2, max_length=2, description="Where it was found in the image.")


class Look(Record):
    """One extra look during the approach (re-perception)."""

    height_m: float = Field(description="Camera height above the chosen grasp at the look.")
    status: Literal["refined", "replanned", "kept", "skipped"]
    detail: str | None = Field(None, description="Why a look was skipped.")
    camera_speed_mps: float | None = Field(None, description="Camera speed at the shutter.")
    camera_tilt_deg: float | None = None
    target: Literal["out of view", "in place", "moved or covered"] | None = Field(
        None, description="What the depth image shows at the target grasp."
    )
    detections: int | None = Field(None, ge=0)
    moved_mm: float | None = None
    moved_deg: float | None = None
    before: GraspRecord | None = None
    after: GraspRecord | None = None


# The pick record is PickEvent's fields (observe/metrics.py), read once; the schema only narrows these types.
NARROWER = {
    "outcome": Outcome,
    "reason": Reason | None,
    "phases_s": dict[Phase, float],
    "grasp": GraspRecord | None,
    "looks": list[Look],
    "from_recovery": Literal[RECOVERIES] | None,
    "reflex_stage": ReflexStage | None,
    "pressed_by_stage_n": dict[ReflexStage, float],
}


def _pick_fields() -> dict:
    """PickEvent's fields as the report's: required, except those later reports added (`since`), which older
    reports may lack; plus the two the report adds (kind, cycle_s)."""
    hints = get_type_hints(PickEvent)
    out = {}
    for f in dataclasses.fields(PickEvent):
        meta = dict(f.metadata)
        optional = meta.pop("since", None) is not None
        default = (f.default if f.default is not dataclasses.MISSING else f.default_factory()) if optional else ...
        out[f.name] = (NARROWER.get(f.name, hints[f.name]), Field(default, **meta))
        if f.name == "index":
            said = "attempt: a grasp was executed; look: the look found nothing to pick."
            out["kind"] = (Literal["attempt", "look"], Field("attempt", description=said))
    out["cycle_s"] = (float, Field(description="end_s - start_s."))
    return out


class Pick(create_model("PickRecord", __base__=Record, **_pick_fields())):
    __doc__ = PickEvent.__doc__

    @property
    def executed(self) -> bool:
        return self.grasp is not None


def executed(pick: dict) -> bool:
    """A pick from a report.json that planned and carried out a grasp (not a look that found nothing)."""
    return pick.get("grasp") is not None


class RecoveryAction(Record):
    """One rung of the recovery ladder, executed after a look that found nothing to pick."""

    index: int = Field(ge=0)
    kind: Literal[RECOVERIES]
    reason: Reason = Field(description="What the look that started the ladder found: no_grasp or unreachable.")
    start_s: float
    end_s: float
    duration_s: float = Field(ge=0)
    phases_s: dict[str, float]
    found: bool = Field(description="The rung found a grasp to pick.")
    moved: bool | None = Field(description="disturb: the pile looked different afterwards.")
    next_pick: Outcome | None = Field(
        description="Outcome of the pick whose grasp this rung found; for a push that moved the pile, of the next "
        "executed pick."
    )
    detail: str | None
    perception_measured_s: float = Field(ge=0)
    planning_measured_s: float = Field(ge=0)
    overrun_s: float = Field(ge=0)
    tracking_error_rad: float = Field(ge=0)
    reflex_n: float | None = Field(
        None, ge=0, description="drag, disturb: the collision reflex stopped the push, at this force."
    )


class RecoveryTally(Record):
    count: int = Field(ge=0)
    found: int = Field(ge=0, description="Actions that found a grasp.")
    picks: int = Field(ge=0, description="Picks whose grasp came from this kind.")
    delivered: int = Field(ge=0, description="Of those, the ones that delivered their object.")
    time_s: float = Field(ge=0)


class LeftObject(Record):
    name: str
    position_m: list[float] = Field(description="Its base position relative to the source tote's floor centre.")
    wall_gaps_m: list[float] = Field(description="Its bounding box's gap to the nearest wall along x, along y.")
    top_m: float = Field(description="The top of its bounding box above the tote floor.")
    place: Literal["open", "wall", "corner"] = Field(
        description="Within 3 cm of no wall, of one, or of two (or of a corner insert)."
    )
    reach: str | None = Field(None, description="Why the gripper cannot take it, where the part's shape says so.")


class Drop(Record):
    name: str
    cause: str = Field(description="What the cell was doing when the object left both totes (cell/referee/drops.py).")
    pick: int | None = Field(description="The attempt under way then, if any.")
    at_s: float | None = Field(description="Cell time when it left; null when it left unseen between samples.")
    position_m: list[float] = Field([], description="Where it lies at the end, in the world frame.")


class Timing(Record):
    """Where the episode's wall time went, from the cell's own timers (runner.timing)."""

    setup_s: float = Field(ge=0, description="From the start (network, scene, pile) to the first attempt.")
    physics_s: float = Field(ge=0, description="From the first attempt on: inside pybullet's stepSimulation.")
    perception_s: float = Field(ge=0, description="Renders and the proposers' compute.")
    planning_s: float = Field(ge=0, description="IK and trajectory planning, as measured for the clock.")
    recording_s: float = Field(ge=0, description="The rerun recorder's own time, closing the file included.")
    other_s: float = Field(ge=0, description="The rest: the cycle's Python, judging, the report.")
    cpu_s: float = Field(ge=0, description="The whole process's CPU time (user + system), start-up included.")
    first_attempt_unix: float = Field(description="Unix time of the first attempt, to time a command's start-up.")


class Calibration(Record):
    offset_mm: list[float] = Field(description="The camera's true offset from where the cell believes it, x y z.")
    tilt_deg: list[float] = Field(description="Its true tilt from the believed one, as a rotation vector.")


class Sensor(Record):
    """The depth sensor the cell saw through (description/hardware.py DepthSensorConfig; docs/fidelity.md)."""

    model: Literal["d435", "ideal"]
    calibration: Calibration = Field(description="This episode's hand-eye calibration error, drawn from its seed.")


class EpisodeReport(Record):
    """report.json: one episode. Success rate, MPPH and clearance always come together."""

    objects: int = Field(ge=0)
    attempts: int = Field(ge=0, description="Executed grasps: the fingers closed in the bin.")
    successes: int = Field(ge=0)
    success_rate: float = Field(ge=0, le=1, description="Successes per attempt (executed grasp).")
    clearance: float = Field(
        ge=0,
        le=1,
        description="Share of the spawned objects inside the destination tote (no margin: a part on a rim is dropped).",
    )
    mpph: float = Field(ge=0, description="Successful picks per hour of cell time.")
    ideal_mpph: float | None = Field(description="3600 / the ideal cycle; null when no ideal grasp was reachable.")
    sim_time_s: float = Field(ge=0, description="Cell time: the sum of the attempts' cycles.")
    wall_time_s: float = Field(ge=0)
    failures: dict[Failure, int] = Field(description="Failed attempts by reason; looks are in empty_looks_by.")
    causes: dict[str, int] = Field(
        {}, description="Failed grasps by cause, from the simulator's state (cell/referee/forensics.py CAUSES)."
    )
    regrasps: int = Field(0, ge=0, description="Grasps made again after the cell felt the part slip in the lift.")
    reflexes: int = Field(0, ge=0, description="Attempts the arm's collision reflex stopped (robot.reflex).")
    reflexes_by_stage: dict[ReflexStage, int] = Field(
        default_factory=dict,
        description="Collision reflexes by where they stopped the arm: attempts' stages, and the ladder's drags and "
        "pushes (those are not attempts, so `reflexes` does not count them).",
    )
    reflex_switches: int = Field(
        0, ge=0, description="Changes of the reflex's thresholds, each with the arm at rest (robot.reflex.switch_s)."
    )
    reflex_switches_unsettled: int = Field(
        0, ge=0, description="Of those, the ones the arm still swayed for after 0.5 s of holding (switched anyway)."
    )
    peak_force_n: float = Field(0.0, ge=0, description="The largest external force on the arm in any attempt.")
    pressed_n: float = Field(
        0.0, ge=0, description="The largest force any attempt held for the reflex's filter time, on any axis."
    )
    cycle_breakdown_s: dict[Phase, float]
    proposer: str
    seed: int
    recording: str | None
    picks: list[Pick]
    delivered: int = Field(ge=0)
    dropped: int = Field(ge=0)
    remaining: int = Field(ge=0)
    mean_cycle_s: float = Field(ge=0)
    empty_looks: int = Field(ge=0, description="Looks that found nothing to pick: not attempts; their time counts.")
    empty_looks_by: dict[LookResult, int] = Field(
        {}, description="Those looks by what they found: no grasp at all, or none the arm could reach."
    )
    recoveries: dict[Literal[RECOVERIES], RecoveryTally]
    recovery_actions: list[RecoveryAction]
    objects_left: list[str] = Field(description="The objects still in the source tote at the end (as judged).")
    left_where: list[LeftObject] = Field(
        [], description="Where each object left lies (as judged): against a wall, in a corner, or in the open."
    )
    drops: list[Drop] = Field([], description="Each object outside both totes, and when and why it left them.")
    dropped_by: dict[str, int] = Field({}, description="Dropped objects by cause (cell/referee/drops.py DROP_CAUSES).")
    ideal_cycle_s: float | None
    bound_mpph: float | None = Field(
        None,
        description="3600 / the physical lower bound of a cycle for this layout: time-optimal motion at full limits, "
        "stopping only to close and to let go, plus the gripper strokes and one frame's latency.",
    )
    bound_cycle_s: float | None = None
    sim_per_wall: float | None
    object_set: str
    stop_reason: Literal[STOP_REASONS]
    error: str | None
    compute_clock: Literal["budget", "measured"]
    perception_measured_s: float = Field(ge=0)
    planning_measured_s: float = Field(ge=0)
    compute_overrun_s: float = Field(ge=0)
    mpph_with_overrun: float = Field(ge=0)
    mpph_measured_compute: float | None = Field(
        None,
        ge=0,
        description="MPPH had each perception and planning call at rest cost its measured time on this "
        "machine instead of its slot (overruns charged, unused slot time given back); the physics ran the slots.",
    )
    compute_slot_s: float | None = Field(
        None, ge=0, description="The perception slot charged per call in clock=budget."
    )
    compute_slot_source: str | None = Field(None, description="Where that slot comes from: a measurement, or declared.")
    config: dict = Field(description="The full config the episode ran with.")
    timing: Timing | None = Field(None, description="Where the wall time went (null in reports of older versions).")
    sensor: Sensor | None = Field(None, description="The depth sensor and its calibration (null before issue 37).")

    def to_json(self) -> dict:
        return self.model_dump(mode="json")


def json_schema() -> dict:
    schema = EpisodeReport.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema


def write_schema(path: Path = SCHEMA_PATH) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(json_schema(), indent=2) + "\n")


if __name__ == "__main__":
    write_schema()
    print(SCHEMA_PATH)
