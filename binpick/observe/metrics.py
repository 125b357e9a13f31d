"""Pick events and the simulated clock turned into success rate, MPPH and a cycle-time breakdown.

Never touches pybullet: the cell reports what happened and how long each phase took.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field

from binpick.observe.events import PickDone, RecoveryDone

PHASES = ("perception", "planning", "motion", "gripper", "wait", "recovery")
RECOVERIES = ("fallback", "tilted", "drag", "closer_look", "disturb")
LOOKS = ("no_grasp", "unreachable")  # what a look that found nothing to pick found: no grasp, none reachable
FAILURES = ("empty_grasp", "slipped", "missed_destination", "collision", "reflex")  # why an executed grasp failed
REASONS = (*LOOKS, *FAILURES)
OUTCOMES = ("success", "failure")
# Where the collision reflex can stop the arm: an attempt's approach (free space, to the pre-grasp), descent (the
# contact phase's last leg), close, lift and carry, and the ladder's drags and pushes (contact phase).
REFLEX_STAGES = ("approach", "descent", "close", "lift", "carry", "drag", "disturb")


TIMES = ("start_s", "end_s", "perception_measured_s", "planning_measured_s", "overrun_s", "tracking_error_rad")


def _rounded(record) -> dict:
    """A record as a dict, its times to 0.1 ms."""
    d = asdict(record)
    d["phases_s"] = {k: round(v, 4) for k, v in record.phases_s.items()}
    return d | {k: round(d[k], 4) for k in TIMES}


def doc(text: str, **limits) -> dict:
    """A field's description and limits (ge, gt), read by the report's schema (experiments/schema.py), which
    builds its pick record from PickEvent's fields: one definition of a pick."""
    return {"description": text, **limits}


@dataclass
class PickEvent:
    """One attempt, from the capture to the judgement of where the object came to rest, or one look that found
    nothing to pick (kind "look": no grasp was executed, and it is not an attempt)."""

    index: int = field(metadata=doc("The pick's place in the episode, from 0.", ge=0))
    outcome: str = field(metadata=doc("success or failure (OUTCOMES)."))
    reason: str | None = field(metadata=doc("Why it failed (REASONS); null on success."))
    start_s: float = field(metadata=doc("Cell time at the capture."))
    end_s: float = field(metadata=doc("Cell time at the judgement."))
    phases_s: dict[str, float] = field(default_factory=dict, metadata=doc("Cell time of this attempt by phase."))
    object: str | None = field(default=None, metadata=doc("The part the grasp aimed at."))
    grasp: dict | None = field(default=None, metadata=doc("The grasp executed (after any looks); null when none was."))
    candidates: int = field(default=0, metadata=doc("Grasps proposed at the capture.", ge=0))
    pile: int = field(default=0, metadata=doc("Objects in the source tote at the capture.", ge=0))
    perception_measured_s: float = field(default=0.0, metadata=doc("Measured perception compute.", ge=0))
    planning_measured_s: float = field(default=0.0, metadata=doc("Measured planning compute.", ge=0))
    collision: bool = field(
        default=False,
        metadata=doc(
            "The guarded descent stopped short of the grasp (short_mm, the cell's), or the arm touched the source "
            "tote on the way down (the judge's notes)."
        ),
    )
    closed_width_m: float | None = field(default=None, metadata=doc("The finger width once closed."))
    detail: str | None = field(default=None, metadata=doc('Where in the cycle it went wrong, e.g. "lost during lift".'))
    overrun_s: float = field(
        default=0.0, metadata=doc("Measured compute beyond its budget: recorded, not charged.", ge=0)
    )
    tracking_error_rad: float = field(
        default=0.0, metadata=doc("Largest joint tracking error while following trajectories.", ge=0)
    )
    looks: list[dict] = field(default_factory=list, metadata=doc("Extra looks on the way down (re-perception)."))
    refined: bool = field(default=False, metadata=doc("An extra look changed the grasp."))
    moved_mm: float | None = field(
        default=None, metadata=doc("How far the looks moved the grasp point, first plan to final.")
    )
    moved_deg: float | None = field(default=None, metadata=doc("And how far they turned its opening direction."))
    from_recovery: str | None = field(
        default=None, metadata=doc("The recovery rung that found this grasp (RECOVERIES).", since=1)
    )
    proposed_by: str | None = field(
        default=None,
        metadata=doc(
            "The proposer whose grasp the look planned: the cell's own, or a later tier's (perception.tiers: a "
            "fallback, or tilted); null where a recovery rung found it (from_recovery) or no grasp was planned.",
            since=1,
        ),
    )
    turned: bool = field(
        default=False,
        metadata=doc("The grasp is a copy turned to close along the wall beside it (checks.along_walls).", since=1),
    )
    reused_view: bool = field(
        default=False, metadata=doc("Planned from an earlier pick's top view (motion.picks_per_view).", since=1)
    )
    felt_at_release: bool = field(
        default=False,
        metadata=doc(
            "The fingers still held something when they opened over the destination: what the cell itself knows "
            "of the pick, and what its decisions go by (the outcome is the simulator's judgement).",
            since=1,
        ),
    )
    regrasp: dict | None = field(
        default=None,
        metadata=doc(
            "The finger width fell early in the lift (the part slipping, as the cell felt it) and the cell grasped "
            "again from there: felt_above_grasp_mm, width_drop_mm, and felt_after (the fingers held something "
            "after the re-grasp). See cell/slip.py.",
            since=1,
        ),
    )
    check: str | None = field(
        default=None,
        metadata=doc("The shared grasp checks' verdict on the executed grasp: pass, or the check it failed.", since=1),
    )
    cause: str | None = field(
        default=None,
        metadata=doc(
            "Why an executed grasp failed, from the simulator's state (cell/referee/forensics.py CAUSES).", since=1
        ),
    )
    forensics: dict | None = field(
        default=None,
        metadata=doc(
            "The judge's notes on an executed grasp, from the simulator's state: pad contacts at the close "
            "(count, force, normal against the closing line, patch), the part's centre of mass in the jaw, what the "
            "fingers held, its motion in the hand, the width trace, and what the hand hit on the way down. The cell "
            "never reads them.",
            since=1,
        ),
    )
    peak_force_n: float | None = field(
        default=None,
        metadata=doc("The largest external force on the hand during the attempt, as the arm estimates it.", ge=0,
                     since=1),
    )  # fmt: skip
    pressed_n: float | None = field(
        default=None,
        metadata=doc("The largest force held for the reflex's filter time, on any axis: what it bounds.", ge=0,
                     since=1),
    )  # fmt: skip
    pressed_by_stage_n: dict[str, float] = field(
        default_factory=dict,
        metadata=doc(
            "pressed_n in each stage of the attempt (REFLEX_STAGES): where the hand pressed hardest, as the "
            "reflex reads it. A close that wedges on a part the descent stopped on shows as close above descent.",
            since=1,
        ),
    )
    reflex_n: float | None = field(
        default=None, metadata=doc("Where the collision reflex stopped the arm: the force that tripped it.", ge=0,
                                   since=1)
    )  # fmt: skip
    reflex_threshold_n: float | None = field(
        default=None,
        metadata=doc("The threshold set when the reflex tripped: robot.reflex.free_n or contact_n.", gt=0, since=1),
    )
    reflex_stage: str | None = field(
        default=None, metadata=doc("The part of the attempt the reflex stopped (REFLEX_STAGES).", since=1)
    )
    short_mm: float | None = field(
        default=None,
        metadata=doc(
            "Where the descent's guard stopped the hand: how far short of the planned grasp, along the "
            "approach, the fingers closed, from the arm's own encoders; null where the hand arrived.",
            since=1,
        ),
    )

    def __post_init__(self):
        if self.outcome not in OUTCOMES:
            raise ValueError(f"unknown outcome {self.outcome}")
        if self.outcome == "failure" and self.reason not in REASONS:
            raise ValueError(f"unknown failure reason {self.reason}")

    @property
    def executed(self) -> bool:
        """A grasp was planned and carried out (not a look that found nothing to pick)."""
        return self.grasp is not None

    @property
    def cycle_s(self) -> float:
        return self.end_s - self.start_s

    def to_dict(self) -> dict:
        return _rounded(self) | {"kind": "attempt" if self.executed else "look", "cycle_s": round(self.cycle_s, 4)}


@dataclass
class Recovery:
    """One rung of the recovery ladder, physically executed and on the cell clock: after a look that found
    nothing to pick, another proposer on the same image, closer looks, or a push that disturbs the pile."""

    index: int
    kind: str  # one of RECOVERIES
    reason: str  # why the ladder ran: the look's failure, "no_grasp" or "unreachable"
    start_s: float
    end_s: float
    phases_s: dict[str, float] = field(default_factory=dict)
    found: bool = False  # the rung found a grasp to pick
    moved: bool | None = None  # disturb: the pile looked different afterwards
    next_pick: str | None = None  # outcome of the pick this rung found, or (a push) the next executed one
    detail: str | None = None
    perception_measured_s: float = 0.0
    planning_measured_s: float = 0.0
    overrun_s: float = 0.0
    tracking_error_rad: float = 0.0
    reflex_n: float | None = None  # a push or drag the collision reflex stopped: the force that tripped it

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def to_dict(self) -> dict:
        return _rounded(self) | {"duration_s": round(self.duration_s, 4)}


def mpph(successes: int, cell_time_s: float) -> float:
    """Mean picks per hour: successful picks per hour of simulated cell time."""
    return 3600.0 * successes / cell_time_s if cell_time_s > 0 else 0.0


@dataclass
class EpisodeMetrics:
    objects: int
    events: list[PickEvent] = field(default_factory=list)
    recoveries: list[Recovery] = field(default_factory=list)

    def add(self, event: PickEvent) -> None:
        self.events.append(event)

    def notify(self, event) -> None:
        """As an observer of the cell: every finished pick and recovery is tallied."""
        if isinstance(event, PickDone):
            self.add(event.event)
        elif isinstance(event, RecoveryDone):
            self.recoveries.append(event.recovery)

    @property
    def attempts(self) -> int:
        """Executed grasps: the fingers closed in the bin. Looks that found nothing are not attempts."""
        return sum(e.executed for e in self.events)

    @property
    def empty_looks(self) -> int:
        return sum(not e.executed for e in self.events)

    @property
    def successes(self) -> int:
        return sum(e.outcome == "success" for e in self.events)

    @property
    def success_rate(self) -> float:
        return self.successes / self.attempts if self.attempts else 0.0

    @property
    def cell_time_s(self) -> float:
        """Every cycle and every recovery action: the time a real cell pays."""
        return sum(e.cycle_s for e in self.events) + sum(r.duration_s for r in self.recoveries)

    @property
    def mpph(self) -> float:
        return mpph(self.successes, self.cell_time_s)

    def breakdown(self) -> dict[str, float]:
        total = Counter()
        for e in self.events:
            total.update(e.phases_s)
        total["recovery"] += sum(r.duration_s for r in self.recoveries)
        return {k: round(total.get(k, 0.0), 4) for k in PHASES}

    def recovery_summary(self) -> dict:
        """Counts by kind, the picks that came from each kind and how many succeeded, and the time they took."""
        out = {}
        for kind in RECOVERIES:
            rs = [r for r in self.recoveries if r.kind == kind]
            out[kind] = {
                "count": len(rs),
                "found": sum(r.found for r in rs),
                "picks": sum(r.next_pick is not None for r in rs),
                "delivered": sum(r.next_pick == "success" for r in rs),
                "time_s": round(sum(r.duration_s for r in rs), 4),
            }
        return out

    def failures(self) -> dict[str, int]:
        """Failed attempts by reason; looks that found nothing are not among them (`looks`)."""
        counts = Counter(e.reason for e in self.events if e.executed and e.outcome == "failure")
        return {r: counts.get(r, 0) for r in FAILURES}

    def reflexes_by_stage(self) -> dict[str, int]:
        """Collision reflexes by where they stopped the arm: attempts' stages and the ladder's rungs."""
        counts = Counter(e.reflex_stage for e in self.events if e.reflex_n is not None)
        counts.update(r.kind for r in self.recoveries if r.reflex_n is not None)
        return {s: counts.get(s, 0) for s in REFLEX_STAGES}

    def looks(self) -> dict[str, int]:
        """Looks that found nothing to pick, by what they found."""
        counts = Counter(e.reason for e in self.events if not e.executed)
        return {r: counts.get(r, 0) for r in LOOKS}

    def summary(self, delivered: int, dropped: int, remaining: int) -> dict:
        return {
            "objects": self.objects,
            "attempts": self.attempts,
            "successes": self.successes,
            "success_rate": round(self.success_rate, 4),
            "clearance": round(delivered / self.objects, 4) if self.objects else 0.0,
            "delivered": delivered,
            "dropped": dropped,
            "remaining": remaining,
            "mpph": round(self.mpph, 2),
            "sim_time_s": round(self.cell_time_s, 4),
            "failures": self.failures(),
            "causes": dict(Counter(e.cause for e in self.events if e.cause).most_common()),
            "regrasps": sum(e.regrasp is not None for e in self.events),
            "reflexes": sum(e.reflex_n is not None for e in self.events),
            "reflexes_by_stage": self.reflexes_by_stage(),
            "peak_force_n": max((e.peak_force_n or 0.0 for e in self.events), default=0.0),
            "pressed_n": max((e.pressed_n or 0.0 for e in self.events), default=0.0),
            "cycle_breakdown_s": self.breakdown(),
            "mean_cycle_s": round(self.cell_time_s / self.attempts, 4) if self.attempts else 0.0,
            "empty_looks": self.empty_looks,
            "empty_looks_by": self.looks(),
            "recoveries": self.recovery_summary(),
        }
