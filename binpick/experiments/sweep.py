"""Sweeps: a grid of configurations x seeds, run in parallel, resumable, one table of episodes.

Layout of a sweep directory:
  sweep.json                      what was asked (base settings, grid, seeds); a rerun must match it
  episodes.jsonl                  one line per finished or failed episode, appended as they end
  <config>/seed_<s>/report.json   each episode's report, and run.rrd its recording

Episodes run on `binpick.core.parallel` worker processes, or on a Ray cluster with `ray=`. A rerun skips every
episode with an "ok" line; episodes that errored run again, and their newest line wins.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from binpick.core import ray_backend
from binpick.core.errors import BinpickError
from binpick.experiments import outdir

EPISODES = "episodes.jsonl"
SPEC = "sweep.json"
PROTOCOLS = {
    # The VGN / GIGA clutter-removal protocol: rounds of 5 objects, a round ends after 2 failures in a row or
    # at the first look that finds no grasp (no recovery), as those papers count it.
    "pile5": ["scene.objects=5", "episode.max_consecutive_failures=2", "recovery.enabled=false"],
}
ROW_KEYS = (
    "objects", "attempts", "successes", "success_rate", "clearance", "delivered", "mpph", "ideal_mpph", "bound_mpph",
    "sim_time_s", "wall_time_s", "failures", "causes", "regrasps", "cycle_breakdown_s", "stop_reason",
    "reflexes", "peak_force_n", "pressed_n", "mpph_measured_compute", "empty_looks",
)  # fmt: skip


@dataclass(frozen=True)
class Episode:
    config: str  # directory-safe name of the grid point
    overrides: tuple[str, ...]  # the grid point's KEY=VALUE settings
    seed: int

    @property
    def key(self) -> str:
        return f"{self.config}/seed_{self.seed}"


@dataclass
class SweepSpec:
    objects: int | None = None
    config: str | None = None  # YAML path
    base: list[str] = field(default_factory=list)  # --set KEY=VALUE with one value
    grid: dict[str, list[str]] = field(default_factory=dict)  # --set KEY=V1,V2,...
    seeds: list[int] = field(default_factory=list)
    variants: dict[str, list[str]] = field(default_factory=dict)  # --variant NAME=KEY=V,KEY=V: named settings
    protocol: str | None = None
    record: bool = True

    def episodes(self) -> list[Episode]:
        keys = list(self.grid)
        out = []
        for variant, settings in (self.variants or {"": []}).items():
            points = itertools.product(*(self.grid[k] for k in keys)) if keys else [()]
            for values in points:
                overrides = (*settings, *(f"{k}={v}" for k, v in zip(keys, values)))
                name = config_name(keys, values)
                if variant:
                    name = variant if not keys else f"{variant}_{name}"
                out.extend(Episode(name, overrides, s) for s in self.seeds)
        return out

    def overrides_for(self, ep: Episode) -> list[str]:
        out = list(PROTOCOLS.get(self.protocol, []))
        if self.objects is not None:
            out.append(f"scene.objects={self.objects}")
        return [*out, *self.base, *ep.overrides, f"seed={ep.seed}"]


def config_name(keys, values) -> str:
    if not keys:
        return "default"
    parts = [f"{k.split('.')[-1]}={v}" for k, v in zip(keys, values)]
    return re.sub(r"[^A-Za-z0-9_.=+-]", "_", "_".join(parts))


def parse_variants(items: list[str]) -> dict[str, list[str]]:
    """--variant NAME=KEY=VALUE[,KEY=VALUE...]: a named set of settings; NAME= alone is the defaults."""
    out: dict[str, list[str]] = {}
    for item in items:
        name, eq, rest = item.partition("=")
        if not eq or not re.fullmatch(r"[A-Za-z0-9_.+-]+", name):
            raise BinpickError(f"--variant '{item}': expected NAME=KEY=VALUE,... with a name of letters, digits, _.+-")
        if name in out:
            raise BinpickError(f"--variant {name} is given twice")
        settings = [kv for kv in split_values(rest) if kv]
        for kv in settings:
            if "=" not in kv:
                raise BinpickError(f"--variant {name}: '{kv}' is not KEY=VALUE")
        out[name] = settings
    return out


MAX_SEEDS = 100_000  # a grid of episodes that would take years is a typo, and its rows would fill the memory


def parse_seeds(text: str) -> list[int]:
    """ "0:50" (50 seeds, 0..49), "3,5,8", or "7"."""
    try:
        if ":" in text:
            lo, hi = (int(x) for x in text.split(":", 1))
            if hi - lo > MAX_SEEDS:
                raise BinpickError(f"--seeds '{text}' names {hi - lo:,} seeds; at most {MAX_SEEDS:,} in one sweep")
            seeds = list(range(lo, hi))
        else:
            seeds = [int(x) for x in text.split(",") if x.strip()][: MAX_SEEDS + 1]
            if len(seeds) > MAX_SEEDS:
                raise BinpickError(f"--seeds names over {MAX_SEEDS:,} seeds; at most {MAX_SEEDS:,} in one sweep")
    except ValueError:
        raise BinpickError(f"--seeds '{text}': expected A:B (A up to B-1), a comma list, or one seed") from None
    if not seeds:
        raise BinpickError(f"--seeds '{text}' names no seed")
    return seeds


def split_values(text: str) -> list[str]:
    """Split on commas outside brackets, so list values like [0.5,0,0] survive."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{(" and 1 or 0
        depth -= ch in "]})" and 1 or 0
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    out.append(cur)
    return [v.strip() for v in out]


def parse_sets(items: list[str]) -> tuple[list[str], dict[str, list[str]]]:
    """--set KEY=VALUE stays a base override; --set KEY=V1,V2 becomes a grid axis."""
    base, grid = [], {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise BinpickError(f"--set '{item}': expected KEY=VALUE or KEY=V1,V2,...")
        values = split_values(value)
        if len(values) == 1:
            base.append(item)
        else:
            if key in grid:
                raise BinpickError(f"--set {key} is given twice")
            grid[key] = values
    return base, grid


# ---- one episode, in a worker ------------------------------------------------------------------
def run_one(payload: dict) -> dict:
    """Worker entry: run one episode and return its row for the table."""
    from binpick.config import load_config
    from binpick.experiments.runner import run_episode

    cfg = load_config(payload["config"], payload["overrides"])
    out = Path(payload["out"])
    report = run_episode(cfg, out, record=payload["record"])
    return summary_row(report)


def summary_row(report: dict) -> dict:
    from binpick.experiments.schema import executed

    row = {k: report.get(k) for k in ROW_KEYS}
    done = [p for p in report["picks"] if executed(p)]
    row["executed"] = len(done)
    row["executed_successes"] = sum(p["outcome"] == "success" for p in done)
    return row


# ---- the sweep ------------------------------------------------------------------------------------
OK_ROW_KEYS = ("objects", "attempts", "successes", "success_rate", "clearance", "delivered", "mpph", "failures",
               "cycle_breakdown_s")  # what the report reads of a finished episode  # fmt: skip
ROW_TYPES = {"failures": dict, "cycle_breakdown_s": dict}  # the rest are numbers
SHARES = ("success_rate", "clearance")  # within 0-1
_WARNED: set = set()


def load_rows(out: Path) -> dict[str, dict]:
    """The newest line per episode key. A line that is not an episode row (torn by a killed run, or not
    what this tool writes) is skipped, with one warning that names it; its episode runs again on resume.
    A file that is not UTF-8 is an error: it is not a table this tool wrote."""
    rows: dict[str, dict] = {}
    out = Path(out)
    path = out / EPISODES
    if not path.is_file():
        return rows
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise BinpickError(f"{path} is not UTF-8 text; it is not a table binpick sweep wrote") from None
    skipped = []
    for n, line in enumerate(text.splitlines(), 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a torn line: its episode had not finished writing
        why = row_problem(row, out)
        if why:
            skipped.append((n, why))
            continue
        rows[row["key"]] = row
    if skipped and (str(path), tuple(skipped)) not in _WARNED:
        _WARNED.add((str(path), tuple(skipped)))
        n, why = skipped[0]
        more = f" and {len(skipped) - 1} more" if len(skipped) > 1 else ""
        print(f"binpick: warning: {path}: skipped line {n} ({why}){more}; those episodes run again on resume",
              file=sys.stderr)  # fmt: skip
    return rows


def unlisted_rows(out: Path, listed: dict[str, dict]) -> dict[str, dict]:
    """Rows for the finished episodes the table (`listed`, load_rows') lacks (a torn line, say), from their own
    report.json: a report lists every episode whose report is intact. Resuming still runs them again."""
    from binpick.experiments.schema import EpisodeReport

    found = {}
    for path in sorted(Path(out).glob("*/seed_*/report.json")):
        config, seed = path.parent.parent.name, path.parent.name.removeprefix("seed_")
        key = f"{config}/seed_{seed}"
        if key in listed or not seed.isdigit():
            continue
        try:
            report = EpisodeReport.model_validate_json(path.read_text()).to_json()
        except (OSError, ValueError):
            continue
        row = {"key": key, "config": config, "overrides": [], "seed": int(seed), "dir": f"{config}/seed_{seed}"}
        found[key] = row | {"status": "ok", **summary_row(report)}
    return found


def row_problem(row, out: Path | None = None) -> str | None:
    """Why a parsed line is not an episode row, or None: its keys and types, figures that are finite and possible
    (shares within 0-1, nothing negative, no more successes than attempts), a dir inside the sweep (`out`)."""
    if not isinstance(row, dict):
        return f"a JSON {type(row).__name__}, not an object"
    if not isinstance(row.get("key"), str) or row.get("status") not in ("ok", "error"):
        return "no key, or a status other than ok or error"
    if not isinstance(row.get("config"), str) or not isinstance(row.get("seed"), int):
        return "no config name or seed"
    if (
        out is not None
        and isinstance(row.get("dir"), str)
        and not (out / row["dir"]).resolve().is_relative_to(out.resolve())
    ):
        return f"its dir {row['dir']!r} lies outside the sweep directory"
    if row["status"] == "ok":
        missing = [k for k in ("dir", *OK_ROW_KEYS) if row.get(k) is None]
        if missing:
            return f"an ok row without {', '.join(missing)}"
        wrong = [k for k in OK_ROW_KEYS if not isinstance(row[k], ROW_TYPES.get(k, (int, float))) or row[k] is True
                 or row[k] is False]  # fmt: skip
        if wrong:
            return f"{', '.join(wrong)} of the wrong type"
        figures = [k for k in OK_ROW_KEYS if k not in ROW_TYPES]
        bad = [k for k in figures if not math.isfinite(row[k]) or row[k] < 0 or (k in SHARES and row[k] > 1)]
        if bad:
            return f"{', '.join(f'{k} {row[k]}' for k in bad)}: not a possible figure"
        if row["successes"] > row["attempts"] or row["delivered"] > row["objects"]:
            return "more successes than attempts, or more parts delivered than there were"
    return None


def _check_spec(out: Path, spec: SweepSpec) -> None:
    path = out / SPEC
    mine = asdict(spec)
    if path.is_file():
        try:
            theirs = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise BinpickError(f"{path} is corrupt (not JSON); move it away to start this sweep afresh") from None
        if not isinstance(theirs, dict) or not isinstance(theirs.get("grid", {}), dict):
            raise BinpickError(f"{path} is not a sweep description; move it away to start this sweep afresh")
        same = {k: theirs.get(k) for k in ("objects", "config", "base", "protocol")}
        if same != {k: mine[k] for k in same}:
            raise BinpickError(f"{out} holds a sweep with other base settings ({path}); use another --out")
        # The grid and seeds may grow: union, so the directory keeps describing everything in it.
        for k, vals in theirs.get("grid", {}).items():
            mine["grid"][k] = list(dict.fromkeys([*vals, *mine["grid"].get(k, [])]))
        mine["seeds"] = sorted(set(theirs.get("seeds", [])) | set(mine["seeds"]))
        mine["variants"] = {**theirs.get("variants", {}), **mine["variants"]}
    outdir.write_json(path, mine)


def run_sweep(
    spec: SweepSpec,
    out: Path,
    workers: int,
    ray: str | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
    task: str = "binpick.experiments.sweep:run_one",
) -> dict:
    """Run every episode of the spec not already finished in `out`; returns counts.

    `task` ("module:function") runs one episode from its payload and returns its row; tests swap it.
    """
    from binpick.config import load_config
    from binpick.perception.factory import resolve_plugin

    out = Path(out)
    episodes = spec.episodes()
    for ep in {e.config: e for e in episodes}.values():
        cfg = load_config(spec.config, spec.overrides_for(ep))  # a bad key or value fails here, once, in one line
        resolve_plugin(cfg.perception.proposer)  # and a plugin that cannot be imported, before any episode runs
    with outdir.claim(out, "sweep directory"):
        return _run_claimed(spec, out, episodes, workers, ray, progress, task)


def _run_claimed(spec, out: Path, episodes, workers, ray, progress, task) -> dict:
    _check_spec(out, spec)
    done = {k for k, r in load_rows(out).items() if r["status"] == "ok"}
    todo = [e for e in episodes if e.key not in done]
    by_key = {e.key: e for e in todo}
    finished = len(episodes) - len(todo)
    counts = {"skipped": finished, "ok": 0, "error": 0}
    if ray and todo:
        ray_backend.connect(ray)  # before the progress bar, so a bad address is one clear line
    if progress is not None:
        progress(finished, len(episodes), counts)
    tasks = [
        (
            e.key,
            dict(
                config=spec.config,
                overrides=spec.overrides_for(e),
                out=str(out / e.config / f"seed_{e.seed}"),
                record=spec.record,
            ),
        )
        for e in todo
    ]
    outdir.terminate_torn_line(out / EPISODES)  # else the next row joins the fragment and is lost with it
    with open(out / EPISODES, "a") as table:

        def on_outcome(o) -> None:
            nonlocal finished
            ep = by_key[o.key]
            row = {"key": o.key, "config": ep.config, "overrides": list(ep.overrides), "seed": ep.seed}
            row["dir"] = f"{ep.config}/seed_{ep.seed}"
            row |= {"status": "ok", **o.value} if o.ok else {"status": "error", "error": o.error}
            table.write(json.dumps(row) + "\n")
            table.flush()
            counts[row["status"]] += 1
            finished += 1
            if progress is not None:
                progress(finished, len(episodes), counts)

        if ray:
            ray_backend.run_tasks(ray, tasks, on_outcome, task)
        else:
            from binpick.core.parallel import run_tasks

            run_tasks(task, tasks, workers, on_outcome)
    return counts
