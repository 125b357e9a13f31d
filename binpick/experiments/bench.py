"""`binpick bench`: a fixed, versioned suite of named scenarios over fixed seeds, for any proposer.

The suite runs on the sweep machinery (resumable, parallel): each scenario is one named configuration, and
`<out>/bench.json` summarises them with 95% intervals. Change a scenario or the seeds only with a new
SUITE_VERSION, so that two bench.json files of one version always measured the same thing.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from binpick import __version__
from binpick.core.errors import BinpickError
from binpick.experiments import outdir
from binpick.experiments.aggregate import by_config, mean_ci, pooled_success
from binpick.experiments.provenance import machine

SUITE_VERSION = "2"  # 2: deep_straight added, and the default cell's tote changed under the others (issue 23)
SEEDS = (1000, 1001, 1002, 1003, 1004)  # apart from the tuning seeds (400-404) and the README's (300-309)
QUICK_SEEDS = 2
BENCH = "bench.json"


STRAIGHT_TOTE = (  # the cell before issue 23: straight tote, the smaller destination, the stock fingers
    "source.wall_slope_deg=0", "source.corner_m=0", "source.fillet_m=0", "source.inner_size_m=[0.44,0.34,0.15]",
    "destination.inner_size_m=[0.40,0.28,0.15]", "robot.gripper.fingers=franka",
)  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    settings: tuple[str, ...]


SCENARIOS = (
    Scenario("clutter", "30 objects of the training set, dropped as a pile",
             ("scene.objects=30", "scene.object_set=random_train")),
    Scenario("test_split", "30 objects of the held-out test set, as a pile",
             ("scene.objects=30", "scene.object_set=random_test")),
    Scenario("small_far", "30 objects at 0.6 of their size, seen from the usual 0.6 m",
             ("scene.objects=30", "scene.scale=0.6")),
    Scenario("packed", "12 primitives stood upright side by side (GIGA's packed)",
             ("scene.objects=12", "scene.object_set=procedural", "scene.layout=packed")),
    Scenario("primitives", "20 procedural primitives (boxes, cylinders, capsules, brackets), as a pile",
             ("scene.objects=20", "scene.object_set=procedural")),
    Scenario("deep_straight", "clutter in the straight-walled tote with square corners, the smaller destination "
             "and the stock fingers (the cell before issue 23)",
             ("scene.objects=30", "scene.object_set=random_train", *STRAIGHT_TOTE)),
)  # fmt: skip


def proposer_settings(proposer: str | None, policy_url: str | None) -> list[str]:
    if proposer and policy_url:
        raise BinpickError("give --proposer or --policy-url, not both: the server names its own proposer")
    if policy_url:
        return ["perception.proposer=remote", f"perception.url={policy_url}"]
    return [f"perception.proposer={proposer}"] if proposer else []


def spec_for(settings: list[str], quick: bool, record: bool, scenarios=SCENARIOS):
    from binpick.experiments.sweep import SweepSpec

    seeds = list(SEEDS[:QUICK_SEEDS] if quick else SEEDS)
    variants = {s.name: list(s.settings) for s in scenarios}
    # The proposer is a base setting: a bench directory of another proposer is refused, not mixed in.
    return SweepSpec(base=list(settings), seeds=seeds, variants=variants, record=record)


def run_bench(
    out: Path,
    proposer: str | None = None,
    policy_url: str | None = None,
    quick: bool = False,
    workers: int = 1,
    record: bool = False,
    progress=None,
    scenarios=SCENARIOS,
    task: str = "binpick.experiments.sweep:run_one",
) -> dict:
    """Run the suite into `out` (resuming what is there) and write `out/bench.json`; returns it."""
    from binpick.experiments.sweep import run_sweep

    out = Path(out)
    settings = proposer_settings(proposer, policy_url)
    spec = spec_for(settings, quick, record, scenarios)
    counts = run_sweep(spec, out, workers, progress=progress, task=task)
    bench = summarise(out, proposer or ("remote " + policy_url if policy_url else "graspvdn"), quick, scenarios)
    bench["counts"] = counts
    outdir.write_json(out / BENCH, bench)
    return bench


POOLED = "pooled over attempts, the episodes as the units (never narrower than Wilson)"


def summarise(out: Path, proposer: str, quick: bool, scenarios=SCENARIOS) -> dict:
    from binpick.experiments.sweep import load_rows

    seeds = set(SEEDS[:QUICK_SEEDS] if quick else SEEDS)
    rows = [r for r in load_rows(out).values() if r.get("seed") in seeds]
    aggs = by_config(rows)
    table = {}
    for s in scenarios:
        mine = [r for r in rows if r["config"] == s.name and r["status"] == "ok"]
        agg = aggs.get(s.name, {})
        attempts = sum(r["attempts"] for r in mine)
        successes = sum(r["successes"] for r in mine)
        p, lo, hi = pooled_success(mine)
        table[s.name] = {
            "description": s.description,
            "settings": list(s.settings),
            "episodes": len(mine),
            "errors": agg.get("errors", 0),
            "attempts": attempts,
            "successes": successes,
            "success": {"mean": p, "lo": lo, "hi": hi, "interval": POOLED},
            "clearance": t_interval([r["clearance"] for r in mine], 0.0, 1.0),
            "mpph": t_interval([r["mpph"] for r in mine], 0.0),
            "ideal_mpph": agg.get("ideal_mpph"),
            "stop_reasons": sorted({r["stop_reason"] for r in mine}),
        }
    return {
        "suite": "binpick-bench",
        "suite_version": SUITE_VERSION,
        "binpick_version": __version__,
        "proposer": proposer,
        "quick": quick,
        "seeds": sorted(seeds),
        "machine": machine(),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "scenarios": table,
    }


def t_interval(values: list[float], floor: float, ceiling: float = math.inf) -> dict:
    """Mean and t interval over episodes, clipped to the values the figure can take (a share: 0 to 1)."""
    mean, half = mean_ci(values)
    lo, hi = max(floor, mean - half), min(ceiling, mean + half)
    return {"mean": mean, "lo": lo, "hi": hi, "interval": "Student t over episodes, clipped to the possible range"}


MPPH_MAX = 1e5  # no cell comes near: a pick every 36 ms


class Interval(BaseModel):
    """A figure with its 95% interval; a mean is NaN for a scenario with no episode, and an upper bound may be
    infinite (a t interval over one episode)."""

    model_config = ConfigDict(extra="allow")
    mean: float
    lo: float
    hi: float

    @model_validator(mode="after")
    def _ordered(self) -> Interval:
        if math.isinf(self.mean) or self.lo < 0:
            raise ValueError(f"mean {self.mean}, lo {self.lo}: not an interval of a figure")
        if not math.isnan(self.mean) and not (self.lo <= self.mean + 1e-9 and self.mean <= self.hi + 1e-9):
            raise ValueError(f"mean {self.mean} outside its interval [{self.lo}, {self.hi}]")
        return self


class ScenarioFigures(BaseModel):
    model_config = ConfigDict(extra="allow")
    episodes: int | None = Field(None, ge=0)
    success: Interval
    clearance: Interval
    mpph: Interval

    @model_validator(mode="after")
    def _possible(self) -> ScenarioFigures:
        for name, top in (("success", 1.0), ("clearance", 1.0), ("mpph", MPPH_MAX)):
            if getattr(self, name).mean > top:
                raise ValueError(f"{name} {getattr(self, name).mean} is more than any cell gives ({top:g})")
        return self


class BenchFile(BaseModel):
    """What `report --compare` reads of a bench.json; the rest of it is kept as it is."""

    model_config = ConfigDict(extra="allow")
    suite: Literal["binpick-bench"]
    proposer: str
    scenarios: dict[str, ScenarioFigures]


def load_bench(path: Path) -> dict:
    """A bench.json, checked against the shape `binpick bench` writes; one line naming what is wrong."""
    path = Path(path)
    if path.is_dir():
        path = path / BENCH
    if not path.is_file():
        raise BinpickError(f"no bench.json at {path}; write one with binpick bench --out DIR")
    try:
        bench = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise BinpickError(f"{path} is not JSON; it is not a file binpick bench wrote") from None
    if not isinstance(bench, dict) or bench.get("suite") != "binpick-bench" or "scenarios" not in bench:
        raise BinpickError(f"{path} is not a bench.json (no suite and scenarios)")
    try:
        BenchFile.model_validate(bench)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(x) for x in e["loc"]) or "the file"
        raise BinpickError(f"{path} is not a bench.json binpick wrote: {where}: {e['msg']}") from None
    bench["path"] = str(path)
    return bench


# ---- two suites side by side -------------------------------------------------------------------------------
METRICS = (("success", "success per attempt"), ("clearance", "clearance"), ("mpph", "MPPH"))


def format_interval(stat: dict, digits: int) -> str:
    mean, lo, hi = stat.get("mean"), stat.get("lo"), stat.get("hi")
    if mean is None or mean != mean:
        return "-"
    if lo is None or lo != lo:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def compare_table(a: dict, b: dict) -> tuple[list[str], list[list[str]]]:
    names = list(dict.fromkeys([*a["scenarios"], *b["scenarios"]]))
    head = ["scenario"]
    for _, title in METRICS:
        head += [f"{title}, {a['proposer']}", f"{title}, {b['proposer']}"]
    rows = []
    for n in names:
        cells = [n]
        for key, _ in METRICS:
            digits = 0 if key == "mpph" else 3
            for bench in (a, b):
                stat = bench["scenarios"].get(n, {}).get(key, {})
                cells.append(format_interval(stat, digits))
        rows.append(cells)
    return head, rows


def write_compare(a: dict, b: dict, out: Path) -> dict[str, Path]:
    """compare.md and a self-contained compare.html, with one plot per metric, under `out`."""
    import html

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    notes = []
    if a.get("suite_version") != b.get("suite_version"):
        notes.append(f"suite versions differ ({a.get('suite_version')} vs {b.get('suite_version')}): not the same test")
    if bool(a.get("quick")) != bool(b.get("quick")):
        kind = {True: f"quick ({QUICK_SEEDS} seeds)", False: f"full ({len(SEEDS)} seeds)"}
        notes.append(f"A is a {kind[bool(a.get('quick'))]} bench and B a {kind[bool(b.get('quick'))]} one: their "
                     "intervals and means are not comparable")  # fmt: skip
    if a.get("seeds") != b.get("seeds"):
        notes.append(f"seeds differ ({a.get('seeds')} vs {b.get('seeds')})")
    head, rows = compare_table(a, b)
    png = _compare_plot(a, b, [r[0] for r in rows], out / "compare.png")
    title = f"binpick bench: {a['proposer']} vs {b['proposer']}"
    md = [f"# {title}", "", f"A: `{a['path']}`; B: `{b['path']}`.", ""]
    md += [f"- {n}" for n in notes] + ([""] if notes else [])
    md += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += ["| " + " | ".join(r) + " |" for r in rows]
    md += ["", "Means with 95% intervals: success is pooled over attempts, with the episodes as the units; "
           "clearance and MPPH are means over episodes (Student t).", "", "![comparison](compare.png)", ""]  # fmt: skip
    outdir.write_text(out / "compare.md", "\n".join(md))
    cells = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    page = (
        f"<!doctype html><meta charset='utf-8'><title>{html.escape(title)}</title>"
        "<style>body{font-family:sans-serif;margin:2em}td,th{border:1px solid #ccc;padding:4px 8px}"
        "table{border-collapse:collapse}</style>"
        f"<h1>{html.escape(title)}</h1>"
        + "".join(f"<p>{html.escape(n)}</p>" for n in notes)
        + "<table><tr>"
        + "".join(f"<th>{html.escape(h)}</th>" for h in head)
        + f"</tr>{cells}</table>"
        f"<p><img src='data:image/png;base64,{png}'></p>"
    )
    outdir.write_text(out / "compare.html", page)
    return {"markdown": out / "compare.md", "html": out / "compare.html", "notes": notes}


def _compare_plot(a: dict, b: dict, names: list[str], path: Path) -> str:
    """Both benches' scenarios side by side, one panel per metric, saved to `path`; returns it as base64 PNG."""
    import base64
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 3.6))
    x = np.arange(len(names))
    for ax, (key, title) in zip(axes, METRICS):
        for k, bench in enumerate((a, b)):
            stats = [bench["scenarios"].get(n, {}).get(key, {}) for n in names]
            mean = np.array([s.get("mean", np.nan) for s in stats], dtype=float)
            lo = np.array([s.get("lo", np.nan) for s in stats], dtype=float)
            hi = np.array([s.get("hi", np.nan) for s in stats], dtype=float)
            err = np.nan_to_num(np.stack([mean - lo, hi - mean]), nan=0.0)
            ax.bar(x + (k - 0.5) * 0.38, mean, 0.38, yerr=err, capsize=3, label=bench["proposer"])
        ax.set_title(title)
        ax.set_xticks(x, names, rotation=30, ha="right")
        if key != "mpph":
            ax.set_ylim(0, 1.05)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()
