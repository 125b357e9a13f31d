"""Failed attempts per 100 attempts by cause, sweeps side by side, and each cause split by whether the attempt was
the first on its part or a retry after that part had already failed (or slipped) in the episode.

    .venv/bin/python -m benchmarks.diagnostics.cause_rates NAME=logs/SWEEP[/CONFIG] [...] [--out FILE.md]

The last two tables compare every sweep with the first: the parts that slipped most there beside their record in the
first, and how often as many episodes drawn at random from the first (with replacement, 20 000 draws, seeded) slip
outside the friction cone at least as often in all.

Written to ask where one set of seeds loses against another: a cause whose rate stands apart, or retries on a few
hard parts. Parts are named by their catalogue entry; a pile that holds one entry twice counts them as one part,
so the retry split is an upper bound on retries. The causes are the referee's (ground truth), never the cell's.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from benchmarks.diagnostics.why_failed import run

CONE = "outside the friction cone"
DRAWS = 20_000
TOP_PARTS = 6


def tally(reps: list[dict]) -> tuple[Counter, Counter, int]:
    """(failed attempts by cause, attempts by (first or retry, outcome class), attempts)."""
    causes, split, attempts = Counter(), Counter(), 0
    for r in reps:
        failed, slipped = Counter(), Counter()
        for p in r["picks"]:
            if p["kind"] != "attempt":
                continue
            attempts += 1
            part, ok = p.get("object"), p["outcome"] == "success"
            cause = None if ok else p.get("cause") or p.get("reason") or "?"
            before = "after a cone slip" if slipped[part] else "after a failure" if failed[part] else "first"
            split[(before, "delivered" if ok else "cone slip" if cause == CONE else "other failure")] += 1
            if not ok:
                causes[cause] += 1
                failed[part] += 1
                slipped[part] += cause == CONE
    return causes, split, attempts


def tables(found: dict[str, list[dict]]) -> list[str]:
    tallied = {name: tally(reps) for name, reps in found.items()}
    names = list(tallied)
    every = Counter()
    for causes, _, _ in tallied.values():
        every.update(causes)
    head = "| cause | " + " | ".join(f"{n} ({len(found[n])} ep, {tallied[n][2]} att)" for n in names) + " |"
    lines = ["Failed attempts per 100 attempts (count in brackets).", "", head, "|---" * (len(names) + 1) + "|"]
    for cause, _ in every.most_common():
        cells = [f"{100 * c[cause] / max(a, 1):.1f} ({c[cause]})" for c, _, a in tallied.values()]
        lines.append(f"| {cause} | " + " | ".join(cells) + " |")
    lines += ["", "| sweep | attempt on the part | attempts | delivered | cone slips | other failures |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for name, (_, split, _) in tallied.items():
        for before in ("first", "after a failure", "after a cone slip"):
            row = [split[(before, k)] for k in ("delivered", "cone slip", "other failure")]
            n = sum(row)
            if n:
                share = " | ".join(f"{k} ({k / n:.3f})" for k in row)
                lines.append(f"| {name} | {before} | {n} | {share} |")
    return lines


def per_part(reps: list[dict]) -> tuple[Counter, Counter]:
    """(attempts, cone slips) by part."""
    tried, slipped = Counter(), Counter()
    for r in reps:
        for p in r["picks"]:
            if p["kind"] == "attempt":
                tried[p.get("object")] += 1
                slipped[p.get("object")] += p["outcome"] != "success" and p.get("cause") == CONE
    return tried, slipped


def cone_per_episode(reps: list[dict]) -> list[int]:
    return [int((r.get("causes") or {}).get(CONE, 0)) for r in reps]


def chance_as_many(base: list[int], n: int, at_least: int, seed: int = 0) -> float:
    """Share of DRAWS draws of n episodes from base (with replacement) whose cone slips add up to at_least or more."""
    draws = np.random.default_rng(seed).choice(np.asarray(base), size=(DRAWS, n)).sum(axis=1)
    return float(np.mean(draws >= at_least))


def against_first(found: dict[str, list[dict]]) -> list[str]:
    names = list(found)
    base = names[0]
    tried0, slipped0 = per_part(found[base])
    lines = ["", f"| sweep | part | cone slips / attempts there | in {base} |", "|---|---|---|---|"]
    for name in names[1:]:
        tried, slipped = per_part(found[name])
        for part, k in slipped.most_common(TOP_PARTS):
            if k:
                lines.append(f"| {name} | {part} | {k} / {tried[part]} | {slipped0[part]} / {tried0[part]} |")
    per0 = cone_per_episode(found[base])
    lines += ["", f"| sweep | episodes | cone slips | per episode | {base}: per episode | chance that as many of "
              f"{base}'s episodes slip as often |", "|---|---|---|---|---|---|"]  # fmt: skip
    for name in names[1:]:
        per = cone_per_episode(found[name])
        p = chance_as_many(per0, len(per), sum(per))
        chance = f"{p:.2g}" if p > 0 else f"< 1 in {DRAWS}"
        lines.append(f"| {name} | {len(per)} | {sum(per)} | {sum(per) / len(per):.2f} | "
                     f"{sum(per0) / len(per0):.2f} | {chance} |")  # fmt: skip
    return lines


def _all_tables(found: dict[str, list[dict]]) -> list[str]:
    return tables(found) + (against_first(found) if len(found) > 1 else [])


def main(argv=None) -> int:
    return run(argv, __doc__, "cause_rates", _all_tables)


if __name__ == "__main__":
    raise SystemExit(main())
