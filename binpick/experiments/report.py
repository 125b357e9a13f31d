"""`binpick report DIR`: a sweep's episodes turned into Markdown and a self-contained HTML page with plots.

Reads episodes.jsonl and each episode's report.json (for its picks); writes report.md, report.html,
plots/*.png (for the Markdown) and, per failed pick, a rerun blueprint that opens the recording with that
pick's time span selected.
"""

from __future__ import annotations

import base64
import html
import io
import math
import shlex
from pathlib import Path

from binpick.core.errors import BinpickError
from binpick.experiments.aggregate import by_config
from binpick.experiments.outdir import write_text
from binpick.experiments.schema import EpisodeReport, executed
from binpick.experiments.sweep import load_rows, unlisted_rows
from binpick.observe.metrics import FAILURES, PHASES

MAX_FAILED_LISTED = 200
TITLES = {
    "mpph_success": "MPPH, success per attempt and clearance",
    "cycle_breakdown": "Cycle-time breakdown",
    "failures": "Failure reasons",
    "ideal": "MPPH against the ideal-cycle limit",
    "pile_size": "Success against the pile's object count",
}


def _fmt(x: float, digits: int = 1) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _pm(stat: dict, digits: int = 1) -> str:
    half = stat["ci95"]
    return _fmt(stat["mean"], digits) + ("" if math.isnan(half) else f" ± {_fmt(half, digits)}")


def load(out: Path) -> tuple[list[dict], dict[str, dict], list[dict]]:
    """Rows, per-config aggregates, and every pick of every finished episode (with its episode's row)."""
    listed = load_rows(out)
    rows = list((listed | unlisted_rows(out, listed)).values())
    if not rows:
        raise BinpickError(f"no episodes in {out}; run one with: binpick sweep --out {out} ...")
    picks = []
    for r in rows:
        if r["status"] != "ok":
            continue
        path = out / r["dir"] / "report.json"
        try:
            report = EpisodeReport.model_validate_json(path.read_text()).to_json()
        except (OSError, ValueError):  # unreadable, or not a report of this schema
            continue  # the row holds the figures; only the per-pick views lose this episode
        for p in report["picks"]:
            picks.append(p | {"_row": r, "_recording": report.get("recording"), "_config": report.get("config")})
    return rows, by_config(rows), picks


# ---- plots ------------------------------------------------------------------------------------
def _figures(aggs: dict[str, dict], picks: list[dict]) -> dict[str, object]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(aggs)
    figs = {
        "mpph_success": _headline_bars(plt, aggs, names),
        "cycle_breakdown": _breakdown(plt, aggs, names),
        "failures": _failure_bars(plt, aggs, names),
        "ideal": _against_ideal(plt, aggs, names),
        "pile_size": _by_pile_size(plt, names, picks),
    }
    for f in figs.values():
        f.tight_layout()
    return figs


def _ticks(ax, names: list[str]) -> None:
    short = [n if len(n) <= 28 else n[:27] + "…" for n in names]
    ax.set_xticks(list(range(len(names))), short, rotation=20, ha="right", fontsize=8)


def _label(ax, names: list[str], title: str, ylabel: str, outside: bool = False) -> None:
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    _ticks(ax, names)
    if outside:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1, 1))
    else:
        ax.legend(fontsize=8)


def _err(aggs: dict, names: list[str], key: str) -> list[float]:
    return [0 if math.isnan(aggs[n][key]["ci95"]) else aggs[n][key]["ci95"] for n in names]


def _headline_bars(plt, aggs: dict, names: list[str]):
    x = range(len(names))
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    bars = (("mpph", "MPPH (mean, 95% CI)", "#4c72b0"), ("success_rate", "Success per attempt (mean, 95% CI)",
            "#55a868"), ("clearance", "Clearance (mean, 95% CI)", "#c44e52"))  # fmt: skip
    for ax, (key, title, colour) in zip(axes, bars):
        ax.bar(x, [aggs[n][key]["mean"] for n in names], yerr=_err(aggs, names, key), capsize=4, color=colour)
        ax.set_title(title)
        _ticks(ax, names)
    for ax in axes[1:]:
        ax.set_ylim(0, 1.05)
    return fig


def _breakdown(plt, aggs: dict, names: list[str]):
    fig, ax = plt.subplots(figsize=(7, 3.6))
    bottom = [0.0] * len(names)
    for phase in PHASES:
        vals = [aggs[n]["cycle_s_per_attempt"][phase] for n in names]
        ax.bar(range(len(names)), vals, bottom=bottom, label=phase)
        bottom = [b_ + v for b_, v in zip(bottom, vals)]
    _label(ax, names, "Where the cycle time goes", "seconds per attempt", outside=True)
    return fig


def _failure_bars(plt, aggs: dict, names: list[str]):
    fig, ax = plt.subplots(figsize=(7, 3.6))
    width = 0.8 / len(FAILURES)
    for i, reason in enumerate(FAILURES):
        ax.bar([k + (i - len(FAILURES) / 2) * width for k in range(len(names))],
               [aggs[n]["failures"][reason] for n in names], width=width, label=reason)  # fmt: skip
    _label(ax, names, "Failure reasons", "failed attempts", outside=True)
    return fig


def _against_ideal(plt, aggs: dict, names: list[str]):
    x = range(len(names))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.bar(x, [aggs[n]["ideal_mpph"] for n in names], color="#dddddd", label="ideal-cycle limit")
    ax.bar(x, [aggs[n]["mpph"]["mean"] for n in names], width=0.5, yerr=_err(aggs, names, "mpph"), capsize=4,
           label="measured")  # fmt: skip
    _label(ax, names, "MPPH against the ideal-cycle limit", "MPPH")
    return fig


def _by_pile_size(plt, names: list[str], picks: list[dict]):
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for n in names:
        tally: dict[int, list[int]] = {}
        for p in picks:
            if p["_row"]["config"] == n and executed(p):
                tally.setdefault(p.get("pile", 0), []).append(p["outcome"] == "success")
        if tally:
            sizes = sorted(tally)
            ax.plot(sizes, [sum(tally[s]) / len(tally[s]) for s in sizes], marker="o", label=n[:40])
    ax.set_xlabel("objects in the source tote at the capture")
    ax.set_ylabel("success of executed grasps")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("Success against the pile's object count")
    ax.legend(fontsize=7)
    return fig


# ---- text -------------------------------------------------------------------------------------
def _table(aggs: dict[str, dict]) -> tuple[list[str], list[list[str]]]:
    head = ["configuration", "episodes", "success rate", "MPPH", "ideal MPPH", "clearance", "GSR", "DR", "errors"]
    body = []
    for name, a in aggs.items():
        g = a["gsr"]
        gsr = f"{_fmt(100 * g['mean'])}% [{_fmt(100 * g['lo'])}, {_fmt(100 * g['hi'])}]"
        gsr += f" ({g['successes']}/{g['executed']})"
        body.append([
            name, str(a["episodes"]), _pm(a["success_rate"], 3), _pm(a["mpph"]), _fmt(a["ideal_mpph"]),
            _pm(a["clearance"], 3), gsr, f"{_fmt(100 * a['declutter_rate']['mean'])}%", str(a["errors"]),
        ])  # fmt: skip
    return head, body


def _failed(out: Path, picks: list[dict]) -> list[dict]:
    failed = [p for p in picks if p["outcome"] == "failure" and executed(p)]  # looks are not failed picks
    listed = []
    for p in failed[:MAX_FAILED_LISTED]:
        row = p["_row"]
        rrd = p["_recording"]
        command = None
        if rrd:
            blueprint = out / row["dir"] / f"pick_{p['index']:03d}.rbl"
            if _write_blueprint(blueprint, p, looks=bool(p.get("looks"))):
                command = f"rerun {shlex.quote(str(rrd))} {shlex.quote(str(blueprint))}"
        listed.append(dict(
            config=row["config"], seed=row["seed"], pick=p["index"], reason=p["reason"], detail=p.get("detail") or "",
            at_s=p["start_s"], command=command or "(not recorded)",
        ))  # fmt: skip
    return listed


def _write_blueprint(path: Path, pick: dict, looks: bool) -> bool:
    """The recording's default layout with the pick's time span selected and playback paused."""
    try:
        import rerun as rr
        import rerun.blueprint as rrb

        from binpick.observe import blueprint

        cfg = pick["_config"]
        points = [cfg["robot"]["base_m"], cfg["source"]["center_m"], cfg["destination"]["center_m"]]
        start_s, end_s = pick["start_s"], pick["end_s"]
        bp = rrb.Blueprint(
            blueprint.views(points, looks=looks, maps=True),
            rrb.TimePanel(
                timeline="sim_time",
                play_state="paused",
                loop_mode="selection",
                time_selection=rrb.components.AbsoluteTimeRange(
                    min=rr.TimeInt(seconds=max(start_s - 0.5, 0.0)), max=rr.TimeInt(seconds=end_s + 0.5)
                ),
            ),
            collapse_panels=True,
        )
        bp.save("binpick", str(path))
        return True
    except Exception:  # noqa: BLE001  (a missing blueprint only drops the shortcut, not the listing)
        return False


def write(out: Path) -> dict[str, Path]:
    out = Path(out)
    rows, aggs, picks = load(out)
    figs = _figures(aggs, picks)
    plots = out / "plots"
    plots.mkdir(exist_ok=True)
    images = {}
    for name, fig in figs.items():
        fig.savefig(plots / f"{name}.png", dpi=110)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        images[name] = base64.b64encode(buf.getvalue()).decode()
    import matplotlib.pyplot as plt

    plt.close("all")
    head, body = _table(aggs)
    failed = _failed(out, picks)
    errors = [r for r in rows if r["status"] == "error"]
    md = [f"# binpick sweep: {out}", "", f"{len(rows)} episodes, {len(errors)} errored.", ""]
    md += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += ["| " + " | ".join(cells) + " |" for cells in body]
    md += ["", "Means over episodes ± the 95% t-interval half-width. GSR: successes over executed grasps, with its"
           " 95% interval, the episodes as the units (never narrower than Wilson's). DR: mean share of each pile's"
           " objects delivered.", ""]  # fmt: skip
    md += [f"![{TITLES[n]}](plots/{n}.png)" for n in figs] + [""]
    if errors:
        md += ["## Episodes that errored", ""] + [f"- `{r['key']}`: {r['error']}" for r in errors] + [""]
    md += ["## Failed picks", "", "| configuration | seed | pick | reason | detail | at (s) | open |"]
    md += ["|---|---|---|---|---|---|---|"]
    md += [
        f"| {f['config']} | {f['seed']} | {f['pick']} | {f['reason']} | {f['detail']} | {f['at_s']:.1f} "
        f"| `{f['command']}` |"
        for f in failed
    ]
    write_text(out / "report.md", "\n".join(md) + "\n")  # atomically: a full disk leaves the old report whole
    write_text(out / "report.html", _html(out, rows, head, body, images, failed, errors))
    return {"markdown": out / "report.md", "html": out / "report.html"}


def _html(out, rows, head, body, images, failed, errors) -> str:
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>binpick sweep report</title><style>",
        "body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;font-size:13px}",
        "td,th{border:1px solid #ccc;padding:3px 6px;text-align:left}th{background:#f3f3f3}",
        "code{font-size:12px}img{max-width:100%;display:block;margin:1em 0}</style></head><body>",
        f"<h1>binpick sweep</h1><p>{e(str(out))}: {len(rows)} episodes, {len(errors)} errored.</p>",
        "<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>",
    ]
    parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in cells) + "</tr>" for cells in body]
    parts += ["</table><p>Means over episodes ± the 95% t-interval half-width. GSR: successes over executed grasps "
              "with its 95% interval, the episodes as the units (never narrower than Wilson's). DR: mean share of "
              "each pile's objects delivered.</p>"]  # fmt: skip
    parts += [f"<h2>{e(TITLES[n])}</h2><img class='plot' alt='{e(TITLES[n])}' src='data:image/png;base64,{b}'>"
              for n, b in images.items()]  # fmt: skip
    if errors:
        parts += ["<h2>Episodes that errored</h2><ul>"]
        parts += [f"<li><code>{e(r['key'])}</code>: {e(r['error'])}</li>" for r in errors] + ["</ul>"]
    parts += ["<h2>Failed picks</h2><table><tr><th>configuration</th><th>seed</th><th>pick</th><th>reason</th>"
              "<th>detail</th><th>at (s)</th><th>open the recording there</th></tr>"]  # fmt: skip
    parts += [
        f"<tr><td>{e(f['config'])}</td><td>{f['seed']}</td><td>{f['pick']}</td><td>{e(f['reason'])}</td>"
        f"<td>{e(f['detail'])}</td><td>{f['at_s']:.1f}</td><td><code>{e(f['command'])}</code></td></tr>"
        for f in failed
    ]
    parts += ["</table></body></html>"]
    return "\n".join(parts)
