"""Where the ladder's time goes, for sweeps side by side: each rung's actions, by whether the collision reflex ended
them, with what they moved, the picks that followed, their time and the reflex's force; then every reflex by the leg
of the push or drag it stopped (the record names it since e00cc67), and recovery's share of the cell's time.

    .venv/bin/python -m benchmarks.diagnostics.ladder_time NAME=SWEEP_DIR[#CONFIG] ... [--out FILE.md]

It reads the sweeps' reports only (their recovery_actions). A rung that found nothing to do (no part at a wall the
fingertips reach, the tote looks empty) takes no time and is counted apart.
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from benchmarks.diagnostics.pick_classes import emit, named_sweeps, reports

LEG = re.compile(r"N on the ([a-z ]+)\)")


def rung_rows(name: str, sweep: Path) -> list[str]:
    by = defaultdict(list)
    for r in reports(sweep):
        for a in r["recovery_actions"]:
            ended = "nothing to do" if a["duration_s"] == 0 else "reflex" if a.get("reflex_n") else "no reflex"
            by[(a["kind"], ended)].append(a)
    out = []
    for (kind, ended), acts in sorted(by.items()):
        t = sum(a["duration_s"] for a in acts)
        forces = [a["reflex_n"] for a in acts if a.get("reflex_n")]
        force = f"{np.median(forces):.0f} [{min(forces):.0f}, {max(forces):.0f}]" if forces else "-"
        moved = sum(bool(a.get("moved")) for a in acts)
        picked = sum(a.get("next_pick") == "success" for a in acts)
        out.append(f"| {name} | {kind} | {ended} | {len(acts)} | {moved} | {picked} | {t:.0f} | "
                   f"{t / len(acts):.1f} | {force} |")  # fmt: skip
    return out


def leg_row(name: str, sweep: Path) -> str:
    legs = Counter()
    for r in reports(sweep):
        for a in r["recovery_actions"]:
            m = LEG.search(a.get("detail") or "")
            if a.get("reflex_n"):
                legs[(a["kind"], m.group(1) if m else "not named")] += 1
    return f"| {name} | " + "; ".join(f"{k} {leg} {n}" for (k, leg), n in sorted(legs.items())) + " |"


def share_row(name: str, sweep: Path) -> str:
    reps = reports(sweep)
    sim = sum(r["sim_time_s"] for r in reps)
    rec = sum(r["cycle_breakdown_s"].get("recovery", 0.0) for r in reps)
    return f"| {name} | {len(reps)} | {sim:.0f} | {rec:.0f} | {rec / max(sim, 1e-9):.3f} |"


def main() -> None:
    named, out = named_sweeps(__doc__)
    lines = ["| sweep | episodes | cell time (s) | recovery (s) | recovery share |", "|---|---|---|---|---|",
             *(share_row(n, d) for n, d in named), "",
             "| sweep | rung | ended | actions | moved the pile | followed by a pick | time (s) | mean (s) | "
             "reflex force, median [min, max] (N) |", "|---|---|---|---|---|---|---|---|---|",
             *(line for n, d in named for line in rung_rows(n, d)), "",
             "| sweep | reflexes by rung and leg |", "|---|---|", *(leg_row(n, d) for n, d in named)]  # fmt: skip
    emit(lines, out)


if __name__ == "__main__":
    main()
