"""Rung fallback: the fallback proposers (perception.fallbacks) on the same image; no motion, their compute on
the clock."""

from __future__ import annotations

from binpick.cell.recovery.rung import Rung, register_rung


@register_rung("fallback")
class Fallback(Rung):
    def __call__(self, frame, reason):
        for asked in self.ladder.fallbacks:
            with self.ladder.record("fallback", reason, f"proposer {asked[0]}") as rec:
                plan = self.ladder.plan_from(frame, [asked])
                rec.found = plan is not None
            if plan is not None:
                return plan, rec
        return None
