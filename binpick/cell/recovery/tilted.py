"""Rung tilted: grasps whose approach leans away from the vertical, on the same image, for parts against walls
and in corners where a level palm meets the wall below the rim (perception/tilted.py)."""

from __future__ import annotations

from binpick.cell.recovery.rung import Rung, register_rung
from binpick.perception.tilted import propose_tilted


@register_rung("tilted")
class Tilted(Rung):
    def __call__(self, frame, reason):
        with self.ladder.record("tilted", reason, "proposer tilted") as rec:
            plan = self.ladder.plan_from(frame, [("tilted", propose_tilted, self.cfg.tilted_budget_s)])
            rec.found = plan is not None
        return (plan, rec) if plan is not None else None
