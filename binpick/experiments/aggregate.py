"""Per-configuration statistics over the episodes of a sweep: means with 95% confidence intervals.

Pure arithmetic on the rows of episodes.jsonl (see binpick.experiments.sweep); no simulator, no plotting.
Per-episode figures (success rate, MPPH, clearance) get Student-t intervals over episodes, since
episodes are the independent units. Pooled proportions over grasps (GSR) take the episodes as the units too
(core/stats.pooled), never narrower than Wilson's interval.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

from binpick.core.stats import Z95, mean_ci, pooled, wilson
from binpick.observe.metrics import FAILURES, PHASES

__all__ = ["Z95", "by_config", "mean_ci", "pooled", "pooled_success", "wilson"]


def pooled_success(rows: list[dict]) -> tuple[float, float, float]:
    """Success per attempt pooled over the episodes' rows or reports (`successes`, `attempts`), with its interval
    taking the episodes as the units (core/stats.pooled)."""
    return pooled([r["successes"] for r in rows], [r["attempts"] for r in rows])


def by_config(rows: list[dict]) -> dict[str, dict]:
    """Aggregate the rows of each configuration, in first-seen order."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["config"], []).append(r)
    return {name: aggregate(group) for name, group in groups.items()}


def aggregate(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    out = {
        "episodes": len(ok),
        "errors": len(rows) - len(ok),
        "overrides": rows[0].get("overrides", []) if rows else [],
    }
    for name in ("success_rate", "mpph", "clearance"):
        mean, half = mean_ci([r[name] for r in ok])
        out[name] = {"mean": mean, "ci95": half}
    ideal = [r["ideal_mpph"] for r in ok if r.get("ideal_mpph")]
    out["ideal_mpph"] = sum(ideal) / len(ideal) if ideal else math.nan
    attempts = sum(r["attempts"] for r in ok)
    successes = sum(r["successes"] for r in ok)
    out["attempts"], out["successes"] = attempts, successes
    out["pooled_success_rate"] = successes / attempts if attempts else math.nan
    # The clutter-removal metrics of VGN and GIGA: grasp success rate over executed grasps, and the
    # declutter rate, the mean share of each pile's objects removed.
    executed = sum(r.get("executed", 0) for r in ok)
    held = sum(r.get("executed_successes", 0) for r in ok)
    gsr, lo, hi = pooled([r.get("executed_successes", 0) for r in ok], [r.get("executed", 0) for r in ok])
    out["gsr"] = {"mean": gsr, "lo": lo, "hi": hi, "executed": executed, "successes": held}
    dr, half = mean_ci([r["delivered"] / r["objects"] for r in ok if r["objects"]])
    out["declutter_rate"] = {"mean": dr, "ci95": half}
    phases = Counter()
    for r in ok:
        phases.update(r["cycle_breakdown_s"])
    out["cycle_s_per_attempt"] = {p: phases.get(p, 0.0) / attempts if attempts else math.nan for p in PHASES}
    failures = Counter()
    for r in ok:
        failures.update(r["failures"])
    out["failures"] = {k: failures.get(k, 0) for k in FAILURES}  # rows from before issue 26 held looks here too
    causes = Counter()
    for r in ok:
        causes.update(r.get("causes") or {})  # rows from before causes were reported have none
    out["causes"] = dict(causes.most_common())
    return out


def side_by_side(spec, out: Path, workers: int, summarise, table, markdown: Path | None = None) -> dict:
    """Named variants over the same seeds, as the side-by-side benchmarks run them: the sweep (resumable), then
    `summarise(out, rows)` per variant of the SweepSpec, in its order, and one table, `table(summaries, seeds)`."""
    from binpick.experiments.sweep import load_rows, run_sweep

    run_sweep(spec, out, workers)
    rows = load_rows(out).values()
    summaries = {}
    for name in spec.variants:
        mine = [r for r in rows if r["key"].startswith(f"{name}/") and r["seed"] in spec.seeds and r["status"] == "ok"]
        summaries[name] = summarise(out, mine)
    text = "\n".join(table(summaries, spec.seeds)) + "\n"
    print(text)
    if markdown:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        markdown.write_text(text)
    return summaries
