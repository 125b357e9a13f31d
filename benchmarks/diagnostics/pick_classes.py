"""Issue 49's figures for sweeps side by side: the targets' measures (success per attempt, clearance, MPPH, looks that
found nothing, recovery's share of the cell's time), every class of pick on its own (the cell's own proposer's,
a look tier's, a recovery rung's, tilted or turned along a wall: attempts, success, reflexes, slips and the causes
of failure), the attempts by how far short of the grasp the descent's guard stopped the hand, each recovery rung's
picks per minute of its own time beside the cell's rate, and each sweep against the first paired by seed: the
difference in pooled success per attempt, with an interval from resampling whole seeds (an episode's attempts share
its pile, so Wilson's interval, which takes them as independent, is too narrow for a comparison), and the mean
difference in MPPH and clearance over the seeds both ran, with its t-interval.

    .venv/bin/python -m benchmarks.diagnostics.pick_classes NAME=SWEEP_DIR[#CONFIG] ... [--out FILE.md]

The targets and the paired figures come from each sweep's episode rows, the rest from its reports (the picks carry
proposed_by, from_recovery, turned, short_mm and the grasp). A file of episode rows (records/ keeps them) stands for
a sweep whose reports are gone: its targets and paired figures only.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

from benchmarks.diagnostics.why_failed import attempts
from benchmarks.results import format_interval, headline_stats
from binpick.experiments.sweep import load_rows

TILTED_DEG = 25.0  # an approach this far from the vertical is a tilted grasp (perception/checks.py TOP_DOWN_COS)


def split(sweep: Path) -> tuple[Path, str]:
    """A sweep directory, or DIR#CONFIG for one configuration of a sweep of several."""
    base, _, config = str(sweep).partition("#")
    return Path(base), config or "*"


def reports(sweep: Path) -> list[dict]:
    """The sweep's reports; none for a file of episode rows, whose tables are the targets' and the paired ones."""
    base, config = split(sweep)
    if base.is_file():
        return []
    return [json.loads(p.read_text()) for p in sorted(base.glob(f"{config}/seed_*/report.json"))]


def rows(sweep: Path) -> list[dict]:
    """The sweep's episode rows (`sweep.load_rows`: the newest line per episode, so a resumed sweep's rewritten row
    counts once), or those of such a file itself (the rows records/ keeps), by the same rule."""
    base, config = split(sweep)
    if base.is_file():
        found = [json.loads(line) for line in base.read_text().splitlines() if line.strip()]
        newest = list({r["key"]: r for r in found}.values())
    else:
        newest = list(load_rows(base).values())
    return [r for r in newest if config == "*" or r["config"] == config]


def pick_class(p: dict) -> str:
    if p.get("from_recovery"):
        source = f"rung {p['from_recovery']}"
    else:
        source = f"look: {p.get('proposed_by') or 'own'}"
    g = p.get("grasp") or {}
    lean = np.degrees(np.arccos(np.clip(-g["approach"][2], -1.0, 1.0))) if g.get("approach") else 0.0
    shape = "tilted" if lean > TILTED_DEG else "turned along a wall" if p.get("turned") else "top-down"
    return f"{source}, {shape}"


def targets(name: str, sweep: Path) -> str:
    done = [r for r in rows(sweep) if r.get("status", "ok") == "ok"]
    s = headline_stats(done)
    empty = sum(r["empty_looks"] for r in done)
    attempts = sum(r["attempts"] for r in done)
    sim = sum(r["sim_time_s"] for r in done)
    recovery = sum(r["cycle_breakdown_s"]["recovery"] for r in done)
    return (f"| {name} | {s['episodes']} | {attempts} | {format_interval(s['success'], 3)} | "
            f"{format_interval(s['clearance'], 3)} | {format_interval(s['mpph'], 0)} | "
            f"{empty / max(empty + attempts, 1):.3f} | {recovery / max(sim, 1e-9):.3f} |")  # fmt: skip


def grouped(sweep: Path, key) -> dict[str, list[dict]]:
    """The sweep's executed attempts, grouped by key(pick)."""
    by = defaultdict(list)
    for p in attempts(reports(sweep)):
        by[key(p)].append(p)
    return by


def tally(name: str, group: str, picks: list[dict], slips: bool = True) -> str:
    """One group's row: attempts, success, reflexes, (slips,) and the top three causes of failure."""
    ok = sum(p["outcome"] == "success" for p in picks)
    reflex = sum(p.get("reflex_n") is not None for p in picks)
    slipped = f" {sum(p.get('reason') == 'slipped' for p in picks)} |" if slips else ""
    causes = Counter(p.get("cause") for p in picks if p["outcome"] != "success" and p.get("cause"))
    top = "; ".join(f"{c} {n}" for c, n in causes.most_common(3)) or "-"
    return f"| {name} | {group} | {len(picks)} | {ok / len(picks):.3f} | {reflex} |{slipped} {top} |"


def classes(name: str, sweep: Path) -> list[str]:
    by = grouped(sweep, pick_class)
    return [tally(name, cls, picks) for cls, picks in sorted(by.items(), key=lambda kv: -len(kv[1]))]


def rungs(name: str, sweep: Path) -> list[str]:
    total = Counter()
    reps = reports(sweep)
    if not reps:  # a file of rows: no rung's record
        return []
    for r in reps:
        for kind, v in r["recoveries"].items():
            total.update({f"{kind}.{k}": x for k, x in v.items()})
    delivered = sum(r["delivered"] for r in reps)
    rate = delivered / max(sum(r["sim_time_s"] for r in reps), 1e-9) * 60
    out = [f"| {name} | the cell | - | - | {delivered} | {rate:.2f} |"]
    for kind in sorted({k.split(".")[0] for k in total}):
        n, t, d = total[f"{kind}.count"], total[f"{kind}.time_s"], total[f"{kind}.delivered"]
        if n:
            out.append(f"| {name} | {kind} | {n} | {t:.0f} | {d} | {d / max(t, 1e-9) * 60:.2f} |")
    return out


SHORT_BINS_MM = (10.0, 20.0, 40.0)  # how far short of the grasp the guard stopped the descent


def short_bin(p: dict) -> str:
    """The pick's descent: arrived, or stopped by its guard so far short of the grasp (short_mm, sensed)."""
    mm = p.get("short_mm")
    if mm is None:
        return "stopped, depth not recorded" if p.get("collision") and "short_mm" not in p else "arrived"
    lo = 0.0
    for hi in SHORT_BINS_MM:
        if mm < hi:
            return f"stopped {lo:.0f}-{hi:.0f} mm short"
        lo = hi
    return f"stopped {lo:.0f} mm or more short"


def stops(name: str, sweep: Path) -> list[str]:
    """Attempts by how their descent ended: success, reflexes and the causes of failure in each."""
    by = grouped(sweep, short_bin)
    order = sorted(by.items(), key=lambda kv: (kv[0] != "arrived", kv[0]))
    return [tally(name, b, picks, slips=False) for b, picks in order]


def finger_flag(p: dict) -> str:
    """The pick's proposer, its view, and the shared check's verdict on its fingers' way down (noted on every
    grasp, in use or not: `check`)."""
    view = "reused view" if p.get("reused_view") else "fresh view"
    blocked = "fingers blocked" if "fingers blocked" in (p.get("check") or "") else "fingers clear"
    return f"{p.get('proposed_by') or 'own'}, {view}, {blocked}"


def flags(name: str, sweep: Path) -> list[str]:
    by = grouped(sweep, finger_flag)
    return [tally(name, k, picks) for k, picks in sorted(by.items())]


HIGH_MM = 20.0  # a descent stopped this far short met the part's top, or what lies beside it, not its sides


def before(reps: list[dict]) -> list[tuple[str, dict]]:
    """Each executed attempt with what the attempt before it on the same part did (the referee names the part:
    a diagnostic's view, never the cell's): the first try, after a stop HIGH_MM or more short, after another
    failure, or after a success (a part let go outside the destination and taken again)."""
    out = []
    for r in reps:
        last: dict[str, str] = {}
        for p in attempts([r]):
            out.append((last.get(p.get("object"), "first try on the part"), p))
            stopped = (p.get("short_mm") or 0.0) >= HIGH_MM
            last[p.get("object")] = (
                "after a stop 20 mm or more short"
                if stopped
                else "after a success"
                if p["outcome"] == "success"
                else "after another failure"
            )
    return out


def retries(name: str, sweep: Path) -> list[str]:
    """Attempts by what the attempt before on the same part did: how many stopped HIGH_MM or more short, and
    their success."""
    by = defaultdict(list)
    for k, p in before(reports(sweep)):
        by[k].append(p)
    out = []
    for k, picks in sorted(by.items(), key=lambda kv: -len(kv[1])):
        high = sum((p.get("short_mm") or 0.0) >= HIGH_MM for p in picks)
        ok = sum(p["outcome"] == "success" for p in picks)
        out.append(f"| {name} | {k} | {len(picks)} | {high} ({high / len(picks):.3f}) | {ok / len(picks):.3f} |")
    return out


BOOTSTRAP = 4000  # resamples of the seeds for the paired success interval


def paired_success(ours: dict, theirs: dict, seeds: list) -> str:
    """Pooled success per attempt less the base's, with a 95% interval from resampling whole seeds: attempts in
    one episode share its pile, so an interval that takes them as independent (Wilson's) is too narrow."""
    k = np.array([[ours[s]["successes"], ours[s]["attempts"], theirs[s]["successes"], theirs[s]["attempts"]]
                  for s in seeds], dtype=float)  # fmt: skip
    if len(k) < 2:
        return " - |"
    draws = np.random.default_rng(0).integers(0, len(k), (BOOTSTRAP, len(k)))
    t = k[draws].sum(axis=1)
    lo, hi = np.percentile(t[:, 0] / t[:, 1] - t[:, 2] / t[:, 3], [2.5, 97.5])
    return f" {k[:, 0].sum() / k[:, 1].sum() - k[:, 2].sum() / k[:, 3].sum():+.3f} [{lo:+.3f}, {hi:+.3f}] |"


def paired(name: str, sweep: Path, base: Path) -> str:
    """Success, MPPH and clearance against the base sweep, seed by seed, over the seeds both ran."""
    ours, theirs = ({r["seed"]: r for r in rows(d) if r.get("status") == "ok"} for d in (sweep, base))
    seeds = sorted(set(ours) & set(theirs))
    cells = [f"| {name} | {len(seeds)} |", paired_success(ours, theirs, seeds)]
    for key, digits in (("mpph", 1), ("clearance", 3)):
        d = np.array([ours[s][key] - theirs[s][key] for s in seeds], dtype=float)
        half = float(stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
        cells.append(f" {d.mean():+.{digits}f} ± {half:.{digits}f} |" if len(d) else " - |")
    return "".join(cells)


def named_sweeps(doc: str) -> tuple[list[tuple[str, Path]], Path | None]:
    """The command line a sweep diagnostic takes: NAME=DIR[#CONFIG] ..., and --out."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("sweeps", nargs="+", help="NAME=DIR[#CONFIG], each a binpick sweep's output directory")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    return [(s.split("=", 1)[0], Path(s.split("=", 1)[1])) for s in args.sweeps], args.out


def emit(lines: list[str], out: Path | None) -> None:
    text = "\n".join(lines) + "\n"
    if out:
        out.write_text(text)
    print(text)


def main() -> None:
    named, out = named_sweeps(__doc__)
    lines = ["| sweep | episodes | attempts | success per attempt | clearance | MPPH | looks that found nothing / "
             "(looks + attempts) | recovery share of cell time |", "|---|---|---|---|---|---|---|---|",
             *(targets(n, d) for n, d in named), "",
             "| sweep | class of pick | attempts | success | reflexes | slips | causes of failure (top 3) |",
             "|---|---|---|---|---|---|---|", *(line for n, d in named for line in classes(n, d)), "",
             "| sweep | the descent | attempts | success | reflexes | causes of failure (top 3) |",
             "|---|---|---|---|---|---|", *(line for n, d in named for line in stops(n, d)), "",
             "| sweep | proposer, view, the finger check | attempts | success | reflexes | slips | causes of failure "
             "(top 3) |",
             "|---|---|---|---|---|---|---|", *(line for n, d in named for line in flags(n, d)), "",
             "| sweep | the attempt before on the same part | attempts | stopped 20 mm or more short | success |",
             "|---|---|---|---|---|", *(line for n, d in named for line in retries(n, d)), "",
             "| sweep | rung | runs | its time s | delivered after it | picks per minute of its time |",
             "|---|---|---|---|---|---|", *(line for n, d in named for line in rungs(n, d)), "",
             f"| sweep, against {named[0][0]} by seed | seeds | success per attempt (seeds resampled) | MPPH | "
             "clearance |", "|---|---|---|---|---|",
             *(paired(n, d, named[0][1]) for n, d in named[1:])]  # fmt: skip
    emit(lines, out)


if __name__ == "__main__":
    main()
