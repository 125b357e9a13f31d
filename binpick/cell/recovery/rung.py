"""A rung of the recovery ladder: a small class registered by name (`@register_rung`), as the proposers are.
The ladder builds the rungs its config names, in order, and calls each with the frame that found nothing."""

from __future__ import annotations

from typing import ClassVar

STUCK = "stuck"
LOOK_AGAIN = "look again"  # a rung changed the pile: the next look sees something new
# What the drag and the push share:
PUSH_ABOVE_M = 0.12  # approach and leave a push or drag this far above it
GUARD_RAD = 0.008  # a joint this far behind its reference on the way down: the fingers met the pile
CONTACT_LEG_M = 0.03  # with recovery.contact_speed_mps, the guarded leg's gentle part starts this far above the contact

RUNGS: dict[str, type[Rung]] = {}


def register_rung(kind: str):
    def add(cls: type[Rung]) -> type[Rung]:
        cls.kind = kind
        RUNGS[kind] = cls
        return cls

    return add


class Rung:
    """One way to recover; `__call__(frame, reason)` returns (plan, record) where it found a grasp, LOOK_AGAIN
    where it changed the pile, or None. It reads the ladder's shared state and helpers through `ladder`, the
    cell through its ports `p`."""

    kind: ClassVar[str]

    def __init__(self, ladder):
        self.ladder = ladder
        self.p = ladder.p  # the cell's ports
        self.cfg = ladder.cfg  # the recovery section

    def warm_up(self, request) -> None:
        """Load what the rung needs before the clock starts (a model, a proposer's first call)."""

    def __call__(self, frame, reason: str):
        raise NotImplementedError
