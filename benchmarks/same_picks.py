"""Two runs of the same sweep, pick by pick: which episodes give the same picks, and where the others part.

    .venv/bin/python -m benchmarks.same_picks BEFORE AFTER [--out FILE.json]

BEFORE and AFTER are sweep folders (`binpick sweep --out`, or benchmarks.results' `headline` folder) holding the
same configurations and seeds. A pick is the same where its kind, object, outcome, reason, cause, rung, grasp
pose and end time all match. For a refactor every pick must match; for a change of behaviour the table says
where each episode first parted and how the figures moved.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from benchmarks.results import headline_stats
from binpick.core.errors import BinpickError, script_main
from binpick.experiments import outdir
from binpick.experiments.bench import format_interval
from binpick.experiments.sweep import load_rows


def fingerprint(p: dict) -> tuple:
    g = p.get("grasp") or {}
    pose = tuple(g.get(k) and tuple(g[k]) for k in ("position_m", "approach", "opening"))
    return (p["kind"], p["object"], p["outcome"], p["reason"], p.get("cause"), p.get("from_recovery"), pose,
            p.get("end_s"))  # fmt: skip


def first_difference(a: list, b: list) -> int | None:
    """The index of the first pick where two episodes part (a shorter one parts where it ends); None: the same."""
    first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
    return min(len(a), len(b)) if first is None and len(a) != len(b) else first


def _picks(sweep: Path, row: dict) -> list[tuple]:
    return [fingerprint(p) for p in json.loads((sweep / row["dir"] / "report.json").read_text())["picks"]]


def compare(before: Path, after: Path) -> dict:
    rows = {}
    for name, sweep in (("before", before), ("after", after)):
        ok = [r for r in load_rows(sweep).values() if r["status"] == "ok"]
        rows[name] = {(r["config"], r["seed"]): r for r in ok}
    keys = sorted(set(rows["before"]) & set(rows["after"]))
    if not keys:
        raise BinpickError(f"{before} and {after} share no finished episode (configuration and seed)")
    episodes = []
    for key in keys:
        a, b = _picks(before, rows["before"][key]), _picks(after, rows["after"][key])
        first = first_difference(a, b)
        ra, rb = rows["before"][key], rows["after"][key]
        episodes.append({"config": key[0], "seed": key[1], "picks": [len(a), len(b)], "first_difference": first,
                         "successes": [ra["successes"], rb["successes"]], "mpph": [ra["mpph"], rb["mpph"]],
                         "clearance": [ra["clearance"], rb["clearance"]]})  # fmt: skip
    configs = {}
    for c in sorted({k[0] for k in keys}):
        configs[c] = {n: headline_stats([rows[n][k] for k in keys if k[0] == c]) for n in ("before", "after")}
    return {"episodes": episodes, "configs": configs}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--out", type=Path, help="write the comparison (JSON) here")
    args = ap.parse_args()
    result = compare(args.before, args.after)
    eps = result["episodes"]
    same = sum(e["first_difference"] is None for e in eps)
    print(f"the same picks in {same} of {len(eps)} episodes")
    print("| configuration | seed | picks | first difference | successes | MPPH | clearance |")
    print("|---|---|---|---|---|---|---|")
    for e in eps:
        first = "-" if e["first_difference"] is None else f"pick {e['first_difference']}"
        cells = [f"{x} -> {y}" for x, y in (e["picks"], e["successes"], e["mpph"], e["clearance"])]
        print(f"| {e['config']} | {e['seed']} | {cells[0]} | {first} | " + " | ".join(cells[1:]) + " |")
    print("\n| configuration | run | attempts | success | clearance | MPPH |")
    print("|---|---|---|---|---|---|")
    for c, by in result["configs"].items():
        for n, s in by.items():
            print(f"| {c} | {n} | {s['attempts']} | {format_interval(s['success'], 3)} | "
                  f"{format_interval(s['clearance'], 3)} | {format_interval(s['mpph'], 0)} |")  # fmt: skip
    if args.out:
        outdir.write_text(args.out, json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(script_main("same_picks", main))
