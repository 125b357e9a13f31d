"""Rung closer_look: look again from `close_height_m` above each quarter of the tote, where the objects are larger
in the image, and plan from that view (the cell's proposer, then the fallbacks)."""

from __future__ import annotations

import numpy as np

from binpick.cell.recovery.rung import Rung, register_rung
from binpick.core.geometry import top_down_camera


@register_rung("closer_look")
class CloserLook(Rung):
    def __call__(self, frame, reason):
        p = self.p
        wc, ex = p.wc, p.executor
        hx, hy = wc.source.half_inner / 2
        for dx, dy in ((-hx, -hy), (hx, -hy), (-hx, hy), (hx, hy)):
            centre = wc.source.center + [dx, dy, 0.0]
            with self.ladder.record("closer_look", reason, f"above {np.round(centre[:2], 3).tolist()}") as rec:
                q = wc.ik(wc.tcp_for_camera(top_down_camera(centre, self.cfg.close_height_m)), wc.q_observe)
                if q is None:
                    rec.detail += ": out of reach"
                    continue
                ex.move(q, p.moves.fast)
                plan = self.ladder.plan_from(ex.capture(), [(p.sense.name, None, None), *self.ladder.fallbacks])
                rec.found = plan is not None
                if plan is None:
                    ex.move(wc.q_observe, p.moves.fast)
            if plan is not None:
                return plan, rec
        return None
