"""What the ladder's passes give and cost: for sweeps side by side, each pass by its place since the last pick the
cell felt (a pass starts at a look that found nothing), how often a felt pick followed before the next pass, and
the cell time it took; then what the same episodes would have scored had the cell been stuck after N passes
(`recovery.max_passes`), beside the run itself.

    .venv/bin/python -m benchmarks.diagnostics.stuck_tail NAME=SWEEP_DIR[#CONFIG] ... [--passes 1 2 3 4 6 8]

The episodes are deterministic, so with max_passes=N a run is the same as this one up to the look that starts
its (N+1)th pass in a row, where it ends: the table cuts each episode there and counts the picks judged delivered
by then (the run's delivered, less the picks after the cut). It is an estimate: a pass that ran every rung and found
nothing ends the run at its own end rather than at the next look, and a part that dropped into the destination
after the cut still counts. Check a chosen N with a real sweep (`--set recovery.max_passes=N`).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from benchmarks.diagnostics.pick_classes import reports


def passes(report: dict):
    """The episode's ladder passes and felt picks in time order: ("pass", k, start, end), k the pass's place since
    the last pick the fingers felt, and ("felt", 0, start, end). A pass starts at a look that found nothing."""
    k = 0
    for p in sorted(report["picks"], key=lambda p: (p["start_s"], p["end_s"])):
        if p["kind"] == "look" and p["outcome"] == "failure":
            k += 1
            yield "pass", k, p["start_s"], p["end_s"]
        elif p["kind"] == "attempt" and p.get("felt_at_release"):
            k = 0
            yield "felt", 0, p["start_s"], p["end_s"]


def pass_yield(reps: list[dict], last: int = 9) -> dict[int, list]:
    """Per pass index (capped at `last`): [passes, passes a felt pick followed, cell seconds until the next pass or
    that pick's end]."""
    stat: dict[int, list] = defaultdict(lambda: [0, 0, 0.0])
    for r in reps:
        cur = None
        for what, k, start, end in passes(r):
            if what == "pass":
                if cur is not None:
                    stat[cur[0]][2] += start - cur[1]
                cur = (min(k, last), start)
                stat[cur[0]][0] += 1
            elif cur is not None:
                stat[cur[0]][1] += 1
                stat[cur[0]][2] += end - cur[1]
                cur = None
        if cur is not None:
            stat[cur[0]][2] += r["sim_time_s"] - cur[1]
    return dict(stat)


def cut(report: dict, most: int) -> tuple[int, float]:
    """(delivered picks, cell seconds) had the cell been stuck after `most` passes in a row."""
    end = next((stop for what, k, _, stop in passes(report) if what == "pass" and k > most), None)
    if end is None:
        return report["delivered"], report["sim_time_s"]
    later = sum(1 for p in report["picks"] if p["outcome"] == "success" and p["end_s"] > end + 1e-6)
    return report["delivered"] - later, end


def tail_table(name: str, reps: list[dict], options: list[int]) -> list[str]:
    objects = sum(r["objects"] for r in reps)
    run_d, run_t = sum(r["delivered"] for r in reps), sum(r["sim_time_s"] for r in reps)
    lines = [f"| {name}, as run | {run_d} | {run_d / objects:.3f} | {3600 * run_d / run_t:.0f} |"]
    for n in options:
        d = t = 0.0
        for r in reps:
            dn, tn = cut(r, n)
            d, t = d + dn, t + tn
        lines.append(f"| {name}, stuck after {n} | {d:.0f} | {d / objects:.3f} | {3600 * d / t:.0f} |")
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweeps", nargs="+", help="NAME=SWEEP_DIR[#CONFIG]")
    ap.add_argument("--passes", type=int, nargs="+", default=[1, 2, 3, 4, 6, 8], help="max_passes to estimate")
    ap.add_argument("--out", type=Path, help="also write the tables here (markdown)")
    args = ap.parse_args(argv)
    out = []
    for spec in args.sweeps:
        name, _, sweep = spec.partition("=")
        reps = reports(Path(sweep))
        if not reps:
            raise SystemExit(f"stuck_tail: no report.json under {sweep}")
        out += [
            f"## {name} ({len(reps)} episodes)",
            "",
            "| pass since the last felt pick | passes | a felt pick followed | cell s | picks per minute of its time |",
            "|---|---|---|---|---|",
        ]
        for k, (n, y, t) in sorted(pass_yield(reps).items()):
            out.append(f"| {k} | {n} | {y} | {t:.0f} | {60 * y / max(t, 1e-9):.2f} |")
        cell_rate = 60 * sum(r["delivered"] for r in reps) / sum(r["sim_time_s"] for r in reps)
        out += [
            "",
            f"The cell's own rate: {cell_rate:.1f} picks a minute.",
            "",
            "| cell | delivered (estimate) | clearance | MPPH (pooled) |",
            "|---|---|---|---|",
        ]
        out += tail_table(name, reps, args.passes) + [""]
    text = "\n".join(out)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
