"""Why attempts failed: every failed attempt of a sweep by stage and cause, every collision reflex by what the hand
pressed on, and what separates the failures from the successes (the pads' contacts, the grip, the part pinned).

    .venv/bin/python -m benchmarks.diagnostics.why_failed [NAME=]logs/SWEEP[/CONFIG] [...] [--out FILE.md]

Reads the report.json files under each directory (a sweep's, or a run's); the judge's notes in them come from the
simulator and were never the cell's. One table set per directory, side by side where several are given.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import Counter
from pathlib import Path

PINNED_N = 5.0  # a neighbour pressing this hard on the part, or the tote this hard beyond its weight: pinned


def reports(root: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(root.rglob("report.json"))]


def attempts(reps: list[dict]) -> list[dict]:
    return [p for r in reps for p in r["picks"] if p.get("grasp") is not None]


def _hand_part(link: str) -> str:
    if link.endswith("_pad"):
        return "pad"
    if "finger" in link:
        return "finger (bare)"
    return "hand" if "hand" in link or "camera" in link else "arm"


def reflex_row(p: dict) -> dict:
    at = (p.get("forensics") or {}).get("at_reflex") or {}
    contacts = at.get("contacts") or []
    top = contacts[0] if contacts else None
    return {
        "stage": p.get("reflex_stage") or at.get("stage") or "?",
        "force": p.get("reflex_n"),
        "threshold": p.get("reflex_threshold_n"),
        "pressed_on": f"{_hand_part(top['link'])} on {top['what']}" if top else "nothing",
        "pinned": (at.get("neighbours_on_it_n") or 0.0) > PINNED_N,
        "tote_n": at.get("tote_n"),
    }


BARE_N = 0.5  # a finger whose bare aluminium carries less than this presses the part through its pad alone


def on_rubber(p: dict) -> bool | None:
    """Both fingers touch the part and press it through rubber alone; None where the notes do not say."""
    fingers = (p.get("forensics") or {}).get("fingers") or []
    if not fingers or any(f.get("bare_n") is None for f in fingers):
        return None
    return all(f["contacts"] > 0 and f["bare_n"] < BARE_N for f in fingers)


def grip_n(p: dict) -> float | None:
    fingers = (p.get("forensics") or {}).get("fingers") or []
    return min(f["force_n"] for f in fingers) if fingers else None


def _share(xs) -> str:
    xs = [x for x in xs if x is not None]
    return f"{sum(xs)}/{len(xs)}" if xs else "-"


def _median(xs) -> str:
    xs = [x for x in xs if x is not None]
    return f"{statistics.median(xs):.0f}" if xs else "-"


def _places(places) -> str:
    n = Counter(x for x in places if x is not None)
    return " / ".join(str(n.get(k, 0)) for k in ("open", "wall", "corner"))


def tables(name: str, reps: list[dict]) -> list[str]:
    picks = attempts(reps)
    ok = [p for p in picks if p["outcome"] == "success"]
    bad = [p for p in picks if p["outcome"] == "failure"]
    out = [f"### {name}: {len(reps)} episodes, {len(picks)} attempts, {len(ok)} delivered", ""]
    out += ["| failed attempts: cause | count |", "|---|---|"]
    out += [f"| {c} | {n} |" for c, n in Counter(p.get("cause") or p["reason"] for p in bad).most_common()]
    rows = [reflex_row(p) for p in picks if p.get("reflex_n") is not None]
    out += ["", "| reflex: stage | threshold N | pressed on (largest contact) | count | median force N | target pinned "
            "by a neighbour | median tote force on target N |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    groups = Counter((r["stage"], r["threshold"], r["pressed_on"]) for r in rows)
    for (stage, thr, on), n in sorted(groups.items(), key=lambda kv: -kv[1]):
        sel = [r for r in rows if (r["stage"], r["threshold"], r["pressed_on"]) == (stage, thr, on)]
        out.append(f"| {stage} | {thr} | {on} | {n} | {_median(r['force'] for r in sel)} | "
                   f"{sum(r['pinned'] for r in sel)} | {_median(r['tote_n'] for r in sel)} |")  # fmt: skip
    ladder = Counter(a["kind"] for r in reps for a in r.get("recovery_actions", []) if a.get("reflex_n") is not None)
    if ladder:
        out += ["", "ladder reflexes: " + ", ".join(f"{k} {v}" for k, v in ladder.items())]
    out += ["", "| | delivered | failed |", "|---|---|---|"]
    out.append(f"| all pad contacts on rubber at the close | {_share(on_rubber(p) for p in ok)} | "
               f"{_share(on_rubber(p) for p in bad)} |")  # fmt: skip
    out.append(f"| median weaker pad's squeeze at the close, N | {_median(grip_n(p) for p in ok)} | "
               f"{_median(grip_n(p) for p in bad)} |")  # fmt: skip
    holds = lambda ps: Counter((p.get("forensics") or {}).get("holds") for p in ps)  # noqa: E731
    out.append(f"| what the fingers held at the close | {dict(holds(ok))} | {dict(holds(bad))} |")
    around = lambda ps, k: [((p.get("forensics") or {}).get("around") or {}).get(k) for p in ps]  # noqa: E731
    out.append(f"| where the target lay: open / wall / corner | {_places(around(ok, 'place'))} | "
               f"{_places(around(bad, 'place'))} |")  # fmt: skip
    out.append(f"| median gap to the nearest wall, mm | {_median(around(ok, 'wall_mm'))} | "
               f"{_median(around(bad, 'wall_mm'))} |")  # fmt: skip
    out.append(f"| median gap to the nearest neighbour, mm | {_median(around(ok, 'neighbour_mm'))} | "
               f"{_median(around(bad, 'neighbour_mm'))} |")  # fmt: skip
    out.append(f"| re-grasped after a felt slip | {sum(p.get('regrasp') is not None for p in ok)} | "
               f"{sum(p.get('regrasp') is not None for p in bad)} |")  # fmt: skip
    out.append("")
    return out


def summary(name: str, reps: list[dict]) -> str:
    """One row: pooled success (95%, the episodes as the units), clearance and MPPH (means, Student t 95%), and the
    shares of attempts the reflex ended, that slipped, and that re-grasped."""
    from binpick.experiments.aggregate import pooled_success
    from binpick.experiments.bench import format_interval, t_interval

    ok = [r for r in reps if not r.get("error")]
    n = sum(r["attempts"] for r in ok)
    p, lo, hi = pooled_success(ok)
    share = lambda k: sum(r["failures"].get(k, 0) for r in ok) / max(n, 1)  # noqa: E731
    cells = [name, str(len(ok)), format_interval({"mean": p, "lo": lo, "hi": hi}, 3),
             format_interval(t_interval([r["clearance"] for r in ok], 0.0, 1.0), 3),
             format_interval(t_interval([r["mpph"] for r in ok], 0.0), 0), f"{share('reflex'):.3f}",
             f"{share('slipped'):.3f}", f"{sum(r.get('regrasps', 0) for r in ok) / max(n, 1):.2f}",
             str(sum(r.get("dropped", 0) for r in ok))]  # fmt: skip
    return "| " + " | ".join(cells) + " |"


SUMMARY_HEAD = ["| cell | episodes | success per attempt | clearance | MPPH | reflex share | slip share | re-grasps "
                "per attempt | outside both totes |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip


def named_reports(dirs: list[str], tool: str) -> dict[str, list[dict]]:
    """NAME=DIR (or DIR, named by itself) to that directory's reports; NAME=DIR,DIR pools several. A directory
    with no report is one line on stderr and exit status 2."""
    found = {}
    for d in dirs:
        name, where = d.split("=", 1) if "=" in d else (d, d)
        found[name] = [r for one in where.split(",") for r in reports(Path(one))]
        if not found[name]:
            print(f"{tool}: no report.json under {where}", file=sys.stderr)
            raise SystemExit(2)
    return found


def run(argv, doc: str, tool: str, build) -> int:
    """The diagnostics' command line: report directories in, build(found) -> markdown lines, printed and with
    --out also written."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="DIR, or NAME=DIR to name its rows; NAME=DIR,DIR pools sweeps")
    ap.add_argument("--out", type=Path, help="also write the tables to this markdown file")
    args = ap.parse_args(argv)
    text = "\n".join(build(named_reports(args.dirs, tool)))
    print(text)
    if args.out:
        from binpick.experiments.outdir import write_text

        write_text(args.out, text + "\n")
    return 0


def _all_tables(found: dict[str, list[dict]]) -> list[str]:
    lines = [*SUMMARY_HEAD, *(summary(d, reps) for d, reps in found.items()), ""]
    for d, reps in found.items():
        lines += tables(d, reps)
    return lines


def main(argv=None) -> int:
    return run(argv, __doc__, "why_failed", _all_tables)


if __name__ == "__main__":
    raise SystemExit(main())
