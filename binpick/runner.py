"""Run one episode: build the cell, show progress, write report.json and the recording."""

from __future__ import annotations

import json
import math
import signal
import time
from datetime import datetime
from pathlib import Path

from binpick.cell import Cell
from binpick.config import ROOT, Config
from binpick.errors import BinpickError
from binpick.metrics import mpph
from binpick.perception import make_proposer

REPORT_KEYS = (
    "objects", "attempts", "successes", "success_rate", "clearance", "mpph", "ideal_mpph", "sim_time_s",
    "wall_time_s", "failures", "cycle_breakdown_s", "proposer", "seed", "recording", "picks",
)  # fmt: skip


def default_out_dir() -> Path:
    return ROOT / "logs" / datetime.now().strftime("%Y%m%d-%H%M%S")


def make_proposer_from(cfg: Config):
    import binpick.perception.analytic  # noqa: F401  (registers the proposers)

    p = cfg.perception
    if p.proposer == "graspvdn":
        import binpick.perception.graspvdn.proposer  # noqa: F401  (torch loads only when it is used)
    elif p.checkpoint:
        raise BinpickError("--checkpoint applies to the graspvdn proposer only")
    return make_proposer(p.proposer, checkpoint=p.checkpoint, modality=p.modality, width=p.width, approach=p.approach)


class _StopFlag:
    """First Ctrl-C: finish the current attempt, then stop. A second one aborts at once."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, *_):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._previous)
        return False

    def __call__(self) -> bool:
        return self.requested


def build_report(cell: Cell, cfg: Config, stop_reason: str, wall_s: float, recording: Path | None) -> dict:
    where = cell.accounting()
    m = cell.metrics
    report = m.summary(delivered=where["destination"], dropped=where["dropped"], remaining=where["source"])
    ideal = cell.ideal_cycle_s()
    overrun = sum(e.overrun_s for e in m.events)
    report.update(
        ideal_mpph=round(3600.0 / ideal, 2) if ideal and not math.isnan(ideal) else None,
        ideal_cycle_s=round(ideal, 4),
        wall_time_s=round(wall_s, 2),
        sim_per_wall=round(m.cell_time_s / wall_s, 3) if wall_s > 0 else None,
        proposer=cfg.perception.proposer,
        seed=cfg.seed,
        object_set=cfg.scene.object_set,
        stop_reason=stop_reason,
        recording=str(recording) if recording else None,
        compute_clock=cfg.compute.clock,
        perception_measured_s=round(sum(e.perception_measured_s for e in m.events), 4),
        planning_measured_s=round(sum(e.planning_measured_s for e in m.events), 4),
        compute_overrun_s=round(overrun, 4),
        mpph_with_overrun=round(mpph(m.successes, m.cell_time_s + overrun), 2),
        picks=[e.to_dict() for e in m.events],
        config=cfg.model_dump(mode="json"),
    )
    return {k: report[k] for k in REPORT_KEYS} | {k: v for k, v in report.items() if k not in REPORT_KEYS}


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)


def run_episode(cfg: Config, out_dir: Path | None = None, record: bool = True, gui: bool = False, show=None):
    """Run until a stop rule fires (or Ctrl-C); returns the report, also written to out_dir/report.json."""
    out_dir = Path(out_dir) if out_dir else default_out_dir()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BinpickError(f"cannot create output directory {out_dir}: {exc.strerror}") from None
    recorder = None
    if record:
        from binpick.recording import RerunRecorder

        recorder = RerunRecorder(out_dir / "run.rrd")
    t0 = time.perf_counter()
    cell = Cell(cfg, make_proposer_from(cfg), recorder=recorder, gui=gui)
    stop_reason = "interrupted"
    try:
        with _StopFlag() as stop:
            if show is not None:
                show.start(cell)
            try:
                stop_reason = cell.run(on_pick=show.update if show else None, should_stop=stop)
            except KeyboardInterrupt:
                stop_reason = "interrupted"
    finally:
        if show is not None:
            show.stop()
        report = build_report(cell, cfg, stop_reason, time.perf_counter() - t0, recorder.path if recorder else None)
        write_json(out_dir / "report.json", report)
        if recorder is not None:
            recorder.close()
        cell.close()
    return report


__all__ = ["run_episode", "build_report", "REPORT_KEYS"]
