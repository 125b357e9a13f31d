"""The simulator's judgement of a released part: made once the part has come to rest, without holding the cell.

A real cell lets go over the destination and moves on; it does not know when the part stops bouncing, so its
clock must not wait for that either. The judgement waits instead: a pick stays pending until its part rests
(or `episode.rest_timeout_s` after the release), and is judged at the next look, or when the episode ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from binpick.observe.metrics import PickEvent

RESTING_MPS = 0.01
SETTLE_POLL_STEPS = 10


def transfer_failure(held_at_release: bool, delivered: bool) -> tuple[str, str] | None:
    """Why a lifted object is not in the destination, or None when it is."""
    if delivered:
        return None
    if held_at_release:
        return "missed_destination", "came to rest outside the destination"
    return "slipped", "lost during transfer"


@dataclass
class Pending:
    event: PickEvent
    body: int | None  # the released part, still to be judged; None: judged already
    held_at_release: bool = False  # the judge's view: the part was still in the fingers when they opened
    released_s: float = 0.0
    records: list = field(default_factory=list)  # recovery records that take this pick's outcome


class Judge:
    """Picks in the order they ended: each is tallied once it and every earlier one are judged."""

    def __init__(self, clock, world, delivered, tally, rest_timeout_s: float):
        """`delivered(body)`: the referee's verdict on where a part rests; `tally(ev)`: count a judged pick."""
        self.clock, self.world, self.delivered, self.tally = clock, world, delivered, tally
        self.rest_timeout_s = rest_timeout_s
        self.queue: list[Pending] = []

    def later(self, ev: PickEvent, body: int, held_at_release: bool) -> None:
        self.queue.append(Pending(ev, body, held_at_release, self.clock.now_s))

    def done(self, ev: PickEvent) -> None:
        """A pick whose outcome the attempt itself settled."""
        self.queue.append(Pending(ev, None))
        self.ready()

    @property
    def pending_s(self) -> float:
        """Cell time of the picks not tallied yet (already spent)."""
        return sum(p.event.cycle_s for p in self.queue)

    def waiting(self) -> int:
        return len(self.queue)

    def when_judged(self, ev: PickEvent, record) -> None:
        """Give a recovery record the outcome of the pick it led to, now or once that pick is judged."""
        entry = next((p for p in self.queue if p.event is ev), None)
        if entry is None:
            record.next_pick = ev.outcome
        else:
            entry.records.append(record)

    def ready(self, force: bool = False) -> None:
        """Judge and tally, in order, every pick whose part rests or has had its time; with `force`, all."""
        world, timeout = self.world, self.rest_timeout_s
        while self.queue:
            p = self.queue[0]
            if p.body is not None:
                waited = self.clock.now_s - p.released_s
                if not (force or waited >= timeout or world.body_speed(p.body) < RESTING_MPS):
                    return
                self._judge(p)
            self.queue.pop(0)
            for record in p.records:
                record.next_pick = p.event.outcome
            self.tally(p.event)

    def settle(self) -> None:
        """No more picks: let the released parts come to rest (physics steps, billed to no pick), then judge."""
        clock, world = self.clock, self.world
        for _ in range(int(self.rest_timeout_s / clock.dt / SETTLE_POLL_STEPS)):
            if all(p.body is None or world.body_speed(p.body) < RESTING_MPS for p in self.queue):
                break
            clock.step(SETTLE_POLL_STEPS)
        self.ready(force=True)

    def _judge(self, p: Pending) -> None:
        ev = p.event
        failure = transfer_failure(p.held_at_release, self.delivered(p.body))
        if failure is None:
            ev.outcome, ev.reason = "success", None
        else:
            ev.reason, ev.detail = failure
