"""Terminal output: a live progress line during an episode and the summary table at the end."""

from __future__ import annotations

from collections import Counter

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from binpick.observe.events import EpisodeStarted, PickDone, RecoveryDone
from binpick.observe.metrics import PHASES, EpisodeMetrics

NOTE_CHARS = 20  # the last pick's outcome, or the recovery running


class LiveProgress:
    """Picks delivered out of objects spawned, with success rate and MPPH so far."""

    def __init__(self, console: Console | None = None):
        self.console = console or Console(stderr=True)
        # Fits an 80-column terminal whole: 10 + 5 + 51 + 7 columns and the gaps between them.
        self.progress = Progress(
            BarColumn(bar_width=10),
            TextColumn("{task.completed}/{task.total}"),
            TextColumn("{task.fields[stats]}"),
            TimeElapsedColumn(),
            console=self.console,
            transient=False,
        )
        self.task = None
        self.metrics = EpisodeMetrics(objects=0)  # this observer's own tally of the picks it was told of

    def notify(self, event) -> None:
        if isinstance(event, EpisodeStarted):
            self.progress.start()
            self.task = self.progress.add_task("episode", total=len(event.scene.objects), stats="starting")
        elif isinstance(event, RecoveryDone) and self.task is not None:
            self.metrics.notify(event)  # its time is cell time: the running MPPH the report will give
            self.progress.update(self.task, stats=self._stats(f"recovering: {event.recovery.kind}"))
        elif isinstance(event, PickDone):
            ev = event.event
            self.metrics.notify(event)
            if not ev.executed:
                what = "a look found nothing"
            else:
                what = "ok" if ev.outcome == "success" else ev.reason
            self.progress.update(self.task, completed=self.metrics.successes, stats=self._stats(what))

    def _stats(self, note: str) -> str:
        m = self.metrics
        note = note if len(note) <= NOTE_CHARS else note[: NOTE_CHARS - 1] + "…"
        return f"{m.attempts:>3} tries  ok {m.success_rate:.2f}  MPPH {m.mpph:<4.0f}  {note:<{NOTE_CHARS}}"

    def stop(self) -> None:
        self.progress.stop()


def _slot(report: dict) -> str:
    """Beside MPPH: the slot it charged per look, and MPPH at this machine's measured compute."""
    if report.get("compute_clock") != "budget" or report.get("mpph_measured_compute") is None:
        return ""
    return (f"  (perception slot {report['compute_slot_s'] * 1e3:.0f} ms; at this machine's measured compute "
            f"{report['mpph_measured_compute']:.1f})")  # fmt: skip


def summary_table(report: dict) -> Table:
    t = Table(title=f"binpick: {report['proposer']}, seed {report['seed']}, {report['objects']} objects")
    t.add_column("metric")
    t.add_column("value", justify="right")
    rows = [
        ("successes / attempts", f"{report['successes']} / {report['attempts']}"),
        ("success rate", f"{report['success_rate']:.3f}"),
        ("clearance", f"{report['clearance']:.3f}  (dropped {report['dropped']}, left {report['remaining']})"),
        ("MPPH", f"{report['mpph']:.1f}" + _slot(report)),
        ("ideal-cycle MPPH", f"{report['ideal_mpph']:.1f}" if report["ideal_mpph"] else "n/a"),
        ("physical bound", f"{report['bound_mpph']:.1f} MPPH" if report.get("bound_mpph") else "n/a"),
        ("cell time", f"{report['sim_time_s']:.1f} s  (mean cycle {report['mean_cycle_s']:.2f} s)"),
        ("wall time", f"{report['wall_time_s']:.1f} s"),
        ("stopped because", report["stop_reason"]),
        ("looks that found nothing", _looks(report)),
    ]
    left = Counter(o["place"] for o in report.get("left_where", []))
    if left:
        where = ", ".join(f"{left[p]} {LEFT_PLACES[p][left[p] > 1]}" for p in LEFT_PLACES if left[p])
        rows.append(("objects left", f"{sum(left.values())}: {where}"))
    if report.get("dropped_by"):
        why = ", ".join(f"{n} {cause}" for cause, n in report["dropped_by"].items())
        rows.append(("[yellow]dropped outside both totes", f"[yellow]{report['dropped']}: {why}"))
    if report.get("compute_overrun_s"):
        rows.append(
            (
                "[yellow]compute over budget",
                f"[yellow]{report['compute_overrun_s']:.2f} s on this machine, not charged; "
                f"MPPH {report['mpph_with_overrun']:.1f} with it",
            )
        )
    total = sum(report["cycle_breakdown_s"].values()) or 1.0
    for phase in PHASES:
        v = report["cycle_breakdown_s"][phase]
        rows.append((f"  time in {phase}", f"{v:.1f} s  ({100 * v / total:.0f}%)"))
    for reason, n in report["failures"].items():
        if n:
            rows.append((f"  failed attempts: {reason}", str(n)))
    for cause, n in report.get("causes", {}).items():
        rows.append((f"    cause: {cause}", str(n)))
    if report.get("regrasps"):
        rows.append(("  re-grasps after a felt slip", str(report["regrasps"])))
    by_stage = {k: v for k, v in (report.get("reflexes_by_stage") or {}).items() if v}
    if by_stage:
        where = ", ".join(f"{k} {v}" for k, v in by_stage.items())
        rows.append(("  collision reflexes", f"{sum(by_stage.values())}  ({where})"))
    for kind, r in report.get("recoveries", {}).items():
        if r["count"]:
            rows.append(
                (
                    f"  recovery: {kind}",
                    f"{r['count']} ({r['time_s']:.1f} s), {r['delivered']}/{r['picks']} picks from it",
                )
            )
    for k, v in rows:
        t.add_row(k, v)
    return t


def _looks(report: dict) -> str:
    """How many looks found nothing, and what they found: not attempts, and not failed picks."""
    n = report.get("empty_looks", 0)
    by = {k: v for k, v in (report.get("empty_looks_by") or {}).items() if v}
    names = {"no_grasp": "no grasp", "unreachable": "none reachable"}
    return f"{n}  ({', '.join(f'{names[k]} {v}' for k, v in by.items())})" if by else str(n)


LEFT_PLACES = {"corner": ("in a corner", "in corners"), "wall": ("against a wall", "against walls"),
               "open": ("in the open", "in the open")}  # fmt: skip


class TaskProgress:
    """A bar for long batch work (dataset generation, training): call with (done, total, note)."""

    def __init__(self, label: str, console: Console | None = None):
        from rich.progress import MofNCompleteColumn, TimeRemainingColumn

        self.progress = Progress(
            TextColumn(f"[bold]{label}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[note]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=console or Console(stderr=True),
        )
        self.task = None

    def __call__(self, done: int, total: int, note: str = "") -> None:
        if self.task is None:
            self.progress.start()
            self.task = self.progress.add_task(self.progress.columns[0].text_format, total=total, note=note)
        self.progress.update(self.task, completed=done, total=total, note=note)

    def close(self) -> None:
        if self.task is not None:
            self.progress.stop()
