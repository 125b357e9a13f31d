"""Issue 49's cause table: for every look of the cycle that found nothing, and for every part left when the episode
ended, where each part lies (corner, wall, under another part, open floor), which grasps exist for it (the
labeller's: level with the fingers across or along its nearest wall, or only leaning about the opening axis, as the
tilted proposer leans), and the stage that dropped it at that look (nothing proposed on it, every grasp on it
failed the checks, the grasps left lay at failed spots, or none was reachable).

    .venv/bin/python -m benchmarks.diagnostics.parts_at_walls --seeds 400 401 ... [--set KEY=VALUE ...]
        [--workers 2] [--out logs/parts_at_walls.jsonl]

A diagnostic: it watches the cell from outside (the looks, through why_empty_looks' watcher) and changes no
decision; the ground truth it reads (masks, poses, the labeller) is for this table only.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.diagnostics.why_empty_looks import Watched, watch
from binpick.cell import Cell
from binpick.cell.referee import contexts, labeller
from binpick.learn.trials import VISIBLE_PX
from binpick.perception.checks import screen
from binpick.perception.tilted import LEANS_RAD
from binpick.sim import camera

PLACES = ("corner", "wall", "under another part", "open floor")
GRASPS = ("level, across the wall", "level, along the wall", "leaning only", "none")
STAGES = ("nothing proposed on it", "failed the checks", "at failed spots", "not reachable")
ALONG_COS = np.cos(np.pi / 4)  # an opening within 45 degrees of the wall's direction closes along it


def grasp_class(grasps, axis: int) -> str:
    """The best kind of grasp the labeller finds for a part whose nearest wall is normal to `axis` (0: x)."""
    level = [g for g in grasps if g.lean_rad == 0.0 and not g.nudges]
    if any(abs(g.opening[axis]) >= ALONG_COS for g in level):
        return GRASPS[0]
    if level:
        return GRASPS[1]
    return GRASPS[2] if any(not g.nudges for g in grasps) else GRASPS[3]


def stage_of_part(body: int, pixels: dict[str, list[int]]) -> str:
    """The first stage at which the look kept no grasp on this part (`pixels`: the bodies that each stage's
    grasps land on)."""
    for stage, key in zip(STAGES, ("raw", "screened", "candidates")):
        if body not in pixels.get(key, []):
            return stage
    return STAGES[3]


class Traced(Watched):
    """The watcher, noting per part in view what exists for it and which stage let it go."""

    def propose(self, frame, proposer=None):
        proposal, measured = super().propose(frame, proposer)
        if self._look is not None and proposer is not None:  # a later tier of the look (perception.tiers)
            self._look.setdefault("tiers_pixels", []).extend(g.pixel for g in proposal.grasps if g.pixel is not None)
        if self._look is not None and proposer is None:
            self._look["screened_pixels"] = [g.pixel for g in proposal.grasps if g.pixel is not None]
            req = self.sense.request(frame, self.cfg.perception.max_grasps)
            noted, _ = screen(req, self.proposer(req).grasps, self.cfg.checks.model_copy(update={"mode": "note"}))
            self._look["verdicts"] = [(g.pixel, g.info["check"]) for g in noted if g.pixel is not None]
        return proposal, measured

    def plan_pick(self, grasps, avoid_failures: bool = True):
        result = super().plan_pick(grasps, avoid_failures)
        if self._look is not None and "candidates_pixels" not in self._look:
            tries = self.planner.candidates(grasps, avoid_failures)
            self._look["candidates_pixels"] = [g.pixel for g, _ in tries if g.pixel is not None]
        return result

    def attempt(self):
        self._look = {}
        try:
            ev = Cell.attempt(self)  # the cycle's attempt, without the older watcher's table
        finally:
            look, self._look = self._look, None
        if not ev.executed and not self.cycle.looks_empty and "planned" in look:
            self.empty.append(dict(at_s=round(ev.start_s, 2), reason=ev.reason, parts=self.parts(look)))
        return ev

    def parts(self, look: dict | None) -> list[dict]:
        """Every part in the source tote now: its place, its grasps, whether the camera sees it, and (at a look)
        the stage that dropped it."""
        wc = self.wc
        mask = camera.body_mask(wc.world.client, self.cfg.camera, wc.camera_pose())
        parts = self.referee.in_source()
        totes = list(wc.source.bodies)
        ctx = {c.body: c for c in contexts(wc.world.client, [o.body for o in parts], tuple(totes))}
        seen = {o.body for o in parts if (mask == o.body).sum() >= VISIBLE_PX}
        found = labeller(wc).label(sorted(seen), totes, np.random.default_rng(0), leans=LEANS_RAD) if seen else []
        by_body = defaultdict(list)
        for g in found:
            by_body[g.body].append(g)
        look = look or {}
        keys = ("raw", "screened", "candidates", "tiers")
        pixels = {key: _bodies(mask, look.get(f"{key}_pixels", [])) for key in keys}
        verdicts = [v for _, v in look.get("verdicts", [])]
        verdict_bodies = _bodies(mask, [px for px, _ in look.get("verdicts", [])])
        out = []
        for o in parts:
            gaps, place, _ = self.referee.place(o)
            if place == "open" and ctx[o.body].pinned:
                place = "under"
            kind = grasp_class(by_body[o.body], int(np.argmin(gaps))) if o.body in seen else None
            row = dict(name=o.name, place={"open": PLACES[3], "under": PLACES[2]}.get(place, place),
                       wall_m=round(float(max(np.min(gaps), 0.0)), 3), in_view=o.body in seen, grasps=kind)  # fmt: skip
            if look and o.body in seen:
                row["stage"] = stage_of_part(o.body, pixels)
                row["tier_proposed"] = o.body in pixels["tiers"]
                if row["stage"] == STAGES[1]:
                    row["checks"] = sorted({v for b, v in zip(verdict_bodies, verdicts) if b == o.body})
            out.append(row)
        return out


def _bodies(mask: np.ndarray, pixels) -> list[int]:
    h, w = mask.shape
    return [int(mask[min(max(int(round(v)), 0), h - 1), min(max(int(round(u)), 0), w - 1)]) for u, v in pixels]


def run_seed(seed: int, overrides: list[str]) -> dict:
    cell, stop, left = watch(Traced, seed, overrides, lambda c: c.parts(None))
    m = cell.metrics
    return dict(seed=seed, stop=stop, attempts=m.attempts, successes=m.successes, empty=cell.empty, left=left)


def table(rows: list[dict], key: str, cols: tuple[str, ...]) -> list[str]:
    """Parts by place (rows) and `key` (columns), with totals."""
    count = Counter((r["place"], r.get(key)) for r in rows)
    out = [f"| place | {' | '.join(cols)} | parts |", "|---" * (len(cols) + 2) + "|"]
    for place in PLACES:
        n = sum(count[(place, c)] for c in cols)
        out.append(f"| {place} | " + " | ".join(str(count[(place, c)]) for c in cols) + f" | {n} |")
    out.append("| all | " + " | ".join(str(sum(count[(p, c)] for p in PLACES)) for c in cols) + f" | {len(rows)} |")
    return out


def checks_table(rows: list[dict]) -> list[str]:
    count = Counter(c for r in rows for c in {c for v in r.get("checks", []) for c in v.split("; ")})
    return ["| check | parts |", "|---|---|", *(f"| {c} | {n} |" for c, n in count.most_common())]


def report(results: list[dict], label: str) -> str:
    seen = [p for r in results for look in r["empty"] for p in look["parts"] if p["in_view"]]
    left = [p for r in results for p in r["left"]]
    looks = sum(len(r["empty"]) for r in results)
    attempts = sum(r["attempts"] for r in results)
    lines = [f"## {label}", "",
             f"{len(results)} episodes, {attempts} attempts, {looks} looks that found nothing (the tote not yet "
             f"looking empty), {len(left)} parts left at the end.", "",
             "Parts in view at the looks that found nothing, by place and by the grasps that exist for them:", "",
             *table(seen, "grasps", GRASPS), "",
             "The same parts by the first stage of the cell's own proposer that kept no grasp on them:", "",
             *table(seen, "stage", STAGES), "",
             f"Of them, {sum(p.get('tier_proposed', False) for p in seen)} had a grasp from a later tier of the look "
             "(perception.tiers) that passed the checks but was not planned.", "",
             "The checks that dropped the grasps on the parts whose grasps all failed them (a grasp may fail "
             "several):", "", *checks_table(seen), "",
             "Parts left when the episodes ended (in view at the end, by the grasps that exist for them):", "",
             *table([p | {"grasps": p["grasps"] or "not in view"} for p in left], "grasps", (*GRASPS, "not in view")),
             ""]  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(400, 410)))
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--object-set", default="random_test")
    ap.add_argument("--set", nargs="*", default=[], help="config overrides, as binpick run --set")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--label", default="default cell")
    ap.add_argument("--out", type=Path, default=Path("logs/parts_at_walls.jsonl"))
    args = ap.parse_args()
    overrides = [f"scene.objects={args.objects}", f"scene.object_set={args.object_set}", *args.set]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(run_seed, args.seeds, [overrides] * len(args.seeds)))
    with args.out.open("w") as fh:
        for r in results:
            fh.write(json.dumps(r) + "\n")
            print(f"seed {r['seed']}: {r['stop']}, {r['attempts']} attempts, {r['successes']} successes, "
                  f"{len(r['empty'])} empty looks, {len(r['left'])} left", flush=True)  # fmt: skip
    text = report(results, f"{args.label}: seeds {args.seeds[0]}-{args.seeds[-1]}, {args.objects} objects "
                           f"({args.object_set}), set {args.set or '-'}")  # fmt: skip
    args.out.with_suffix(".md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
