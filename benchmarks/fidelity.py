"""The fidelity ledger: each change to the physics or the sensing, measured on the report seeds at its own commit.

    .venv/bin/python -m benchmarks.fidelity run 01_clearance --title "..." --source "..." [--workers 2]
    .venv/bin/python -m benchmarks.fidelity table

`run` sweeps the default cell (GraspVDN, 30 objects) on seeds 300-304 at the current commit and writes
records/fidelity/<step>.json: the commit, the code's id, the episode rows. `table` writes docs/fidelity.md's table
between its markers: one row per step after the baseline, its figures beside the step before it. Steps are
cumulative, so a row's "before" is the row above's "after". Pooled figures: success over attempts (Wilson 95%),
clearance and MPPH means over episodes (Student t 95%), slips counted over all attempts, recovery as a share of
the summed cell time. No default was chosen on these seeds: each change follows its named source.
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import UTC, datetime
from pathlib import Path

from benchmarks.results import REPORT_SEEDS, code_id, commit, headline_stats
from binpick.core.errors import BinpickError, script_main
from binpick.experiments import outdir
from binpick.experiments.bench import format_interval, machine
from binpick.experiments.sweep import SweepSpec, load_rows, row_problem, run_sweep

ROOT = Path(__file__).resolve().parent.parent

STEPS = ROOT / "records" / "fidelity"
DOC = ROOT / "docs" / "fidelity.md"
BEGIN, END = "<!-- fidelity:begin -->", "<!-- fidelity:end -->"


def pooled(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    s = headline_stats(ok)
    cell_s = sum(r["sim_time_s"] for r in ok)
    recovery = sum(r["cycle_breakdown_s"].get("recovery", 0.0) for r in ok)
    extra = {
        "slips": sum(r["failures"].get("slipped", 0) for r in ok),
        "recovery_share": recovery / cell_s if cell_s else float("nan"),
        "reflexes": sum(r.get("reflexes") or 0 for r in ok),
        "peak_force_n": max((r.get("peak_force_n") or 0.0 for r in ok), default=0.0),
    }
    return s | extra


def run(step: str, title: str, source: str, workers: int, overrides: list[str]) -> None:
    out = ROOT / "logs" / "fidelity" / step
    spec = SweepSpec(seeds=REPORT_SEEDS, variants={"graspvdn": list(overrides)}, record=False)
    started = datetime.now(UTC).isoformat(timespec="seconds")
    at, code = commit(), code_id()  # before the sweep: the tree may change while it runs
    run_sweep(spec, out, workers)
    rows = sorted(load_rows(out).values(), key=lambda r: r["seed"])
    STEPS.mkdir(parents=True, exist_ok=True)
    doc = {"step": step, "title": title, "source": source, "commit": at, "code": code,
           "machine": machine(), "started": started, "overrides": overrides, "rows": rows}  # fmt: skip
    outdir.write_json(STEPS / f"{step}.json", doc)
    print(json.dumps({k: v for k, v in pooled(rows).items()}, default=str))


def _cell(stat: dict, digits: int) -> str:
    return format_interval(stat, digits)


def _figures(s: dict) -> list[str]:
    return [_cell(s["success"], 3), _cell(s["clearance"], 3), _cell(s["mpph"], 0), str(s["slips"]),
            f"{s['recovery_share']:.3f}"]  # fmt: skip


STEP_KEYS = ("step", "title", "source", "commit", "rows")


def read_step(path: Path) -> dict:
    """A step file, checked: every figure the table reads is there and possible; else one line naming the file."""
    rerun = f"restore it (git checkout {path.relative_to(ROOT)}) or rerun its step"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise BinpickError(f"{path} is not JSON: {rerun}") from None
    if not isinstance(doc, dict) or any(k not in doc for k in STEP_KEYS) or not isinstance(doc["rows"], list):
        raise BinpickError(f"{path} is not a step file (it needs {', '.join(STEP_KEYS)}): {rerun}")
    for k, row in enumerate(doc["rows"]):
        why = row_problem(row)
        if why is None and row["status"] == "ok" and not isinstance(row.get("sim_time_s"), int | float):
            why = "an ok row without sim_time_s"
        if why:
            raise BinpickError(f"{path}: row {k} is not an episode row ({why}): {rerun}")
    return doc


def table() -> None:
    steps = [read_step(p) for p in sorted(STEPS.glob("*.json"))]
    lines = ["| change | source | commit | success (before → after) | clearance | MPPH | slips | recovery share |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for before, after in zip(steps, steps[1:]):
        b, a = _figures(pooled(before["rows"])), _figures(pooled(after["rows"]))
        cells = [after["title"], after["source"], f"`{after['commit']}`"]
        cells += [f"{x} → {y}" for x, y in zip(b, a)]
        lines.append("| " + " | ".join(cells) + " |")
    base = steps[0] if steps else None
    if base:
        lines += ["", f"The first row's before is `{base['step']}` at `{base['commit']}`: "
                  + ", ".join(_figures(pooled(base["rows"])))]  # fmt: skip
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    outdir.write_text(DOC, head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="sweep seeds 300-304 at this commit and save the step")
    r.add_argument("step")
    r.add_argument("--title", required=True)
    r.add_argument("--source", required=True)
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--set", action="append", default=[], help="KEY=VALUE overrides (a step is normally the defaults)")
    sub.add_parser("table", help="rewrite docs/fidelity.md's table from records/fidelity/*.json")
    args = ap.parse_args()
    if args.cmd == "run":
        run(args.step, args.title, args.source, args.workers, args.set)
    else:
        table()


if __name__ == "__main__":
    sys.exit(script_main("fidelity.py", main))
