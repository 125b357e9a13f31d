"""A speed lever's agreement with the full model (issue 47): one sweep holding both, the same seeds.

    .venv/bin/python -m benchmarks.agreement logs/gate47_press [--full full] [--only rigid,res4] [--out FILE.json]

For each configuration: success pooled over attempts (95 %, the episodes as the units), clearance and MPPH over
episodes (Student t 95 %), and speed (cell seconds per wall second, the episodes' own wall time). The bar: the
lever's pooled success, clearance and MPPH each inside the full model's interval. Then each seed's picks side by
side: the first pick whose object, outcome or reason differs, and the counts. `--out` writes the compact figures
and rows, to commit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from benchmarks.results import headline_stats
from benchmarks.same_picks import first_difference
from binpick.core.errors import BinpickError, script_main
from binpick.experiments import outdir
from binpick.experiments.bench import format_interval
from binpick.experiments.sweep import load_rows

ROOT = Path(__file__).resolve().parent.parent

FIGURES = ("success", "clearance", "mpph")
# Where a lever can lean without leaving the bar: per episode, each against the full model by Welch's t-test.
LEANS = {
    "the ladder's s": lambda r: r["cycle_breakdown_s"].get("recovery", 0.0),
    "collisions": lambda r: r["failures"].get("collision", 0),
    "slips": lambda r: r["failures"].get("slipped", 0),
    "reflexes": lambda r: r["reflexes"],
    "empty looks": lambda r: r["empty_looks"],
}


def leans(full_rows: list[dict], rows: list[dict]) -> dict:
    from scipy.stats import ttest_ind

    out = {}
    for name, of in LEANS.items():
        a, b = [float(of(r)) for r in full_rows], [float(of(r)) for r in rows]
        p = float(ttest_ind(a, b, equal_var=False).pvalue) if len(a) > 1 and len(b) > 1 else float("nan")
        out[name] = {"full": sum(a) / len(a), "lever": sum(b) / len(b), "p": p}
    return out


def picks(sweep: Path, row: dict) -> list[tuple]:
    report = json.loads((sweep / row["dir"] / "report.json").read_text())
    return [(p["object"], p["outcome"], p["reason"]) for p in report["picks"]]


def compare(sweep: Path, full: str, only: list[str] | None = None) -> dict:
    rows = [r for r in load_rows(sweep).values() if r["status"] == "ok"]
    if only:  # the levers to compare; the seeds are those every one of them has finished
        rows = [r for r in rows if r["config"] in {full, *only}]
    configs = sorted({r["config"] for r in rows}, key=lambda c: c != full)
    if full not in configs or len(configs) < 2:
        raise BinpickError(f"{sweep} needs the full model's rows ('{full}') and a lever's beside them")
    seeds = sorted(set.intersection(*({r["seed"] for r in rows if r["config"] == c} for c in configs)))
    if not seeds:
        raise BinpickError(f"{sweep}: no seed has finished in every configuration yet")
    by = {c: {r["seed"]: r for r in rows if r["config"] == c and r["seed"] in seeds} for c in configs}
    out = {"seeds": seeds, "configs": {}}
    base = headline_stats(list(by[full].values()))
    for c in configs:
        mine = list(by[c].values())
        s = headline_stats(mine)
        s["speed"] = sum(r["sim_time_s"] for r in mine) / sum(r["wall_time_s"] for r in mine)
        s["inside"] = {k: base[k]["lo"] <= s[k]["mean"] <= base[k]["hi"] for k in FIGURES}
        diffs = {}
        for seed in seeds:
            a, b = picks(sweep, by[full][seed]), picks(sweep, by[c][seed])
            first = first_difference(a, b)
            diffs[seed] = {"picks": [len(a), len(b)], "first_difference": first,
                           "at": [a[first] if first is not None and first < len(a) else None,
                                  b[first] if first is not None and first < len(b) else None]}  # fmt: skip
        s["picks"] = diffs
        s["leans"] = leans(list(by[full].values()), mine)
        s["rows"] = sorted(mine, key=lambda r: r["seed"])  # the episodes' rows: the next lever's baseline
        out["configs"][c] = s
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--full", default="full", help="the full model's configuration name in the sweep")
    ap.add_argument("--out", type=Path, help="write the figures (JSON) here")
    ap.add_argument("--only", help="compare only these configurations (comma-separated) with the full model")
    args = ap.parse_args()
    result = compare(args.sweep, args.full, args.only.split(",") if args.only else None)
    seeds = result["seeds"]
    print(f"seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}); bar: each figure inside the full model's 95 % interval")
    print("| configuration | episodes | success | clearance | MPPH | cell s per wall s | inside |")
    print("|---|---|---|---|---|---|---|")
    for c, s in result["configs"].items():
        inside = "-" if c == args.full else ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in s["inside"].items())
        print(f"| {c} | {s['episodes']} | {format_interval(s['success'], 3)} | {format_interval(s['clearance'], 3)} "
              f"| {format_interval(s['mpph'], 0)} | {s['speed']:.2f} | {inside} |")  # fmt: skip
    print("\nper episode, beside the full model (Welch's t-test p):")
    print("| configuration | " + " | ".join(LEANS) + " |")
    print("|---|" + "---|" * len(LEANS))
    for c, s in result["configs"].items():
        if c != args.full:
            cells = [f"{v['full']:.1f} -> {v['lever']:.1f} (p {v['p']:.2f})" for v in s["leans"].values()]
            print(f"| {c} | " + " | ".join(cells) + " |")
    for c, s in result["configs"].items():
        if c == args.full:
            continue
        same = sum(d["first_difference"] is None for d in s["picks"].values())
        print(f"{c}: the same picks as the full model on {same} of {len(seeds)} seeds; first differences:")
        for seed, d in s["picks"].items():
            if d["first_difference"] is not None:
                print(f"  seed {seed}: pick {d['first_difference']} of {d['picks']}: {d['at'][0]} -> {d['at'][1]}")
    if args.out:
        outdir.write_text(args.out, json.dumps(result, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(script_main("agreement.py", main))
