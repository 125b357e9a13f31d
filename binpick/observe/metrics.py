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


@dataclass
class PickEvent:
    """One attempt of the pick cycle, from capture to the judgement of where the object came to rest."""

    index: int
    outcome: str  # "success" or "failure"
    reason: str | None  # one of REASONS when the attempt failed
    start_s: float
    end_s: float
    phases_s: dict[str, float] = field(default_factory=dict)
    object: str | None = None
    grasp: dict | None = None
    candidates: int = 0
    pile: int = 0  # objects in the source tote at the capture
    perception_measured_s: float = 0.0
    planning_measured_s: float = 0.0
    collision: bool = False
    closed_width_m: float | None = None
    detail: str | None = None  # where in the cycle it went wrong, e.g. "lost during lift"
    overrun_s: float = 0.0  # measured compute beyond its budget (clock=budget): recorded, not charged
    tracking_error_rad: float = 0.0  # largest joint tracking error while following trajectories
    looks: list[dict] = field(default_factory=list)  # extra looks on the way down (re-perception)
    refined: bool = False  # an extra look changed the grasp
    moved_mm: float | None = None  # how far the looks moved the grasp point, first plan to final
    moved_deg: float | None = None  # and turned its opening direction
    from_recovery: str | None = None  # the recovery rung that found this pick's grasp
    reused_view: bool = False  # planned from an earlier pick's top view (motion.picks_per_view)
    felt_at_release: bool = False  # the fingers still held something when they opened: the cell's own view
    regrasp: dict | None = None  # the width fell in the lift: where, by how much, and what the re-grasp felt
    check: str | None = None  # the shared checks' verdict on the executed grasp (perception/checks.py)
    cause: str | None = None  # why an executed grasp failed, from the judge's notes (cell/referee/forensics.py)
    forensics: dict | None = None  # the judge's notes on an executed grasp: judging only, never the cell's
    peak_force_n: float | None = None  # the largest external force on the arm during the attempt
    pressed_n: float | None = None  # the largest held for the reflex's filter time (per axis)
    reflex_n: float | None = None  # the force at which the collision reflex stopped the arm
    reflex_threshold_n: float | None = None  # the threshold set then (robot.reflex free_n or contact_n)
    reflex_stage: str | None = None  # the part of the attempt it stopped (REFLEX_STAGES)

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
