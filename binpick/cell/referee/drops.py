"""Where parts leave both totes, for the report: judging only, the cell never reads it.

A part is watched while it lies in a tote's column (inside the tote's walls, at any height) or in the
fingers. When it leaves both, the moment is noted with what the cell was doing then and where the part came
from; a part that comes back into a column is forgiven. A part that crosses another column in flight has not
arrived there (seed 413: a neighbour riding on the target flew on over the destination and past it). At the
end, each part that lies outside both totes is reported with the note of its last leaving.
"""

from __future__ import annotations

from collections import Counter

from binpick.sim.world import NEAR_TOTE_M

SAMPLE_S = 1 / 20  # 12 steps at the default 240 Hz
COLUMN_M = 1.0  # how far above the rim a tote's column reaches
FLYING_MPS = 0.3  # faster than this, a part is passing over a column, not in it

DROP_CAUSES = (
    "fell from the hand in the lift", "lost in the swing", "released outside the destination",
    "bounced out at release", "knocked out of the destination", "pushed out by the approach",
    "flung out by the lift", "carried out with the target", "knocked out of the source",
    "moved out by the recovery's drag",
    "moved out by the recovery's disturb", "heaped above the destination's rim",
    "heaped above the source's rim", "unseen",
)  # fmt: skip


class Drops:
    def __init__(self, wc, clock, forensics, referee):
        self.wc, self.clock, self.forensics, self.referee = wc, clock, forensics, referee
        self.came_from = {o.body: "source" for o in self.wc.objects}
        self.leaving: dict[int, dict] = {}
        self._count = 0
        self._every = max(1, round(SAMPLE_S / wc.world.dt))
        self.wc.world.before_step.append(self._step)

    def _step(self) -> None:
        self._count += 1
        if self._count % self._every:
            return
        wc, robot = self.wc, self.wc.robot
        for o in wc.objects:
            where = _column(wc, wc.world.body_position(o.body))
            if where is None and robot.fingers_touching(o.body):
                where = "hand"
            came = self.came_from[o.body]
            if where not in (None, "hand", came) and wc.world.body_speed(o.body) > FLYING_MPS:
                continue  # in flight over the other tote: where it left from still holds
            if where is not None:
                self.came_from[o.body] = where
                self.leaving.pop(o.body, None)
            elif o.body not in self.leaving:
                self.leaving[o.body] = self._why(o.body)

    def _why(self, body: int) -> dict:
        f, clock = self.forensics, self.clock
        ledger = clock.ledger
        came, stage = self.came_from[body], f.stage
        rung = getattr(ledger, "kind", None) if clock.current == "recovery" else None
        if rung is not None:  # a recovery action's own motion: a drag, a push
            return {"cause": f"moved out by the recovery's {rung}", "pick": None, "at_s": round(clock.now_s, 2)}
        if came == "hand":
            cause = {"lift": "fell from the hand in the lift", "transfer": "lost in the swing"}.get(
                stage, "released outside the destination"
            )
        elif came == "destination":
            cause = "bounced out at release" if body == f.released else "knocked out of the destination"
        else:
            # Out of the source during the transfer: it rode up with the held part and fell off in the swing.
            cause = {
                "approach": "pushed out by the approach",
                "lift": "flung out by the lift",
                "transfer": "carried out with the target",
            }.get(stage, "knocked out of the source")
        pick = ledger.index if ledger is not None else None
        return {"cause": cause, "pick": pick, "at_s": round(clock.now_s, 2)}

    def _never_left(self, at) -> str:
        """A part outside both totes that never left their columns lies heaped above a rim."""
        column = _column(self.wc, at)
        return f"heaped above the {column}'s rim" if column else "unseen"

    def report(self) -> list[dict]:
        """Each part outside both totes now, with why it left (`unseen`: between two samples)."""
        out = []
        for o in self.wc.objects:
            if self.referee.where(o.body) != "dropped":
                continue
            at = self.wc.world.body_position(o.body)
            note = self.leaving.get(o.body) or {"cause": self._never_left(at), "pick": None, "at_s": None}
            out.append({"name": o.name, **note, "position_m": [round(float(v), 3) for v in at]})
        return sorted(out, key=lambda d: (d["at_s"] is None, d["at_s"] or 0.0, d["name"]))


def _column(wc, at) -> str | None:
    for name, tote in (("source", wc.source), ("destination", wc.destination)):
        if tote.contains(at, above_rim_m=COLUMN_M, margin_m=NEAR_TOTE_M):
            return name
    return None


def by_cause(drops: list[dict]) -> dict[str, int]:
    counts = Counter(d["cause"] for d in drops)
    order = [*DROP_CAUSES, *sorted(set(counts) - set(DROP_CAUSES))]
    return {c: counts[c] for c in order if counts[c]}
