"""What an episode hands back (Cell.result): the tally and what the referee found, the cycle bounds, the reflex's
switches and the cell's own timers. The runner writes the report from this alone."""

from __future__ import annotations

from dataclasses import dataclass

from binpick.observe.metrics import EpisodeMetrics, PickEvent, mpph


@dataclass(frozen=True)
class Progress:
    """The episode so far, as the cell's tally holds it (picks judged) and the referee counts the source."""

    picks: int  # picks judged: attempts and looks that found nothing
    successes: int
    spawned: int  # parts in the source tote at the start
    remaining: int  # parts still in the source tote (the referee's count)
    cell_time_s: float
    events: tuple[PickEvent, ...]

    @property
    def mpph(self) -> float:
        return mpph(self.successes, self.cell_time_s)

    @property
    def clearance(self) -> float:
        return self.successes / max(1, self.spawned)


@dataclass(frozen=True)
class EpisodeResult:
    """The episode, once over: every judged pick and recovery (metrics), where each part lies (`where`: counts in
    source, destination and dropped; `objects_left`, `left_where`, `drops`), the ideal and bound cycles, the
    reflex's switches, the compute the clock did not bill, the sensor's calibration error, and the wall-clock
    timers since the first attempt."""

    metrics: EpisodeMetrics
    where: dict[str, int]
    objects_left: list[str]
    left_where: list[dict]
    drops: list[dict]
    ideal_s: float
    bound_s: float
    reflex_switches: int
    reflex_unsettled: int
    unused_s: float
    camera_error: object
    proposer: object
    started_wall: tuple[float, float, float, float] | None  # perf_counter, unix time, physics and render wall s
    physics_wall_s: float
    render_wall_s: float
    watched_s: float  # wall time the watched observer (the recording) took
