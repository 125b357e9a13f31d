"""Run one episode: build the cell, show progress, write report.json and the recording."""

from __future__ import annotations

import math
import os
import signal
import time
from datetime import datetime
from pathlib import Path

from binpick.cell import Cell
from binpick.cell.referee.drops import by_cause
from binpick.cell.result import EpisodeResult
from binpick.config import Config, compute_slot_source, perception_budget_s
from binpick.core.errors import (
    BinpickError,
    Terminated,
    on_sigterm,
    one_line,
    restore_stop_handlers,
    set_stop_handler,
)
from binpick.experiments import outdir
from binpick.experiments.schema import EpisodeReport
from binpick.observe.metrics import mpph
from binpick.perception.factory import build_proposer
from binpick.sim.depth_sensor import describe_error

REPORT_KEYS = tuple(EpisodeReport.model_fields)


def default_out_dir() -> Path:
    return Path.cwd() / "logs" / datetime.now().strftime("%Y%m%d-%H%M%S")


def make_proposer_from(cfg: Config):
    return build_proposer(cfg.perception)


class _StopFlag:
    """First Ctrl-C: finish the current attempt, then stop. A second one aborts at once. SIGTERM or SIGHUP (a
    closed terminal) stops at once (raises Terminated); the picks finished so far are reported either way."""

    def __init__(self):
        self.requested = False
        self.saving = False
        self._previous = None
        self._previous_term = None

    def __enter__(self):
        self._previous = signal.signal(signal.SIGINT, self._handle)
        self._previous_term = set_stop_handler(on_sigterm)
        return self

    def _handle(self, *_):
        if self.requested and not self.saving:
            raise KeyboardInterrupt
        self.requested = True

    def hold(self) -> None:
        """The episode has stopped: until the report is saved, a Ctrl-C is noted, never raised (the wrap-up that
        settles the last parts takes seconds, and a third Ctrl-C there lost the whole report)."""
        self.saving = True

    def __exit__(self, *exc):
        signal.signal(signal.SIGINT, self._previous)
        restore_stop_handlers(self._previous_term)
        return False

    def __call__(self) -> bool:
        return self.requested


def proposer_label(cfg: Config, proposer) -> str:
    """The proposer as the user gave it; a served one with the server's own name for it."""
    if cfg.perception.proposer == "remote":
        return f"{getattr(proposer, 'name', 'remote')}@{cfg.perception.url}"
    return cfg.perception.proposer


def timing(result: EpisodeResult, t0: float, extra_recording_s: float = 0.0) -> dict:
    """Where the episode's wall time went, from the cell's own timers: setup (imports after start-up, the
    network, the scene and the pile, up to the first attempt), then from the first attempt on physics
    (stepSimulation), perception (renders and the proposers' compute), planning, the recording, and the
    rest (the cycle's own Python, judging, the report). cpu_s is the whole process's CPU time."""
    now, m = time.perf_counter(), result.metrics
    started = result.started_wall or (now, time.time(), result.physics_wall_s, result.render_wall_s)
    ledgers = [*m.events, *m.recoveries]
    parts = {
        "setup_s": started[0] - t0,
        "physics_s": result.physics_wall_s - started[2],
        "perception_s": result.render_wall_s - started[3] + sum(e.perception_measured_s for e in ledgers),
        "planning_s": sum(e.planning_measured_s for e in ledgers),
        "recording_s": result.watched_s + extra_recording_s,
    }
    parts["other_s"] = max(0.0, now - t0 - sum(parts.values()))
    cpu = os.times()
    out = {k: round(v, 3) for k, v in parts.items()}
    return out | {"cpu_s": round(cpu.user + cpu.system, 2), "first_attempt_unix": round(started[1], 3)}


def build_report(
    result: EpisodeResult, cfg: Config, stop_reason: str, wall_s: float, recording: Path | None, error=None
) -> dict:
    where = result.where
    if stop_reason == "source_empty" and where["source"]:
        stop_reason = "looked_empty"  # the cell saw an empty bin; the referee counts parts still in it
    m = result.metrics
    report = m.summary(delivered=where["destination"], dropped=where["dropped"], remaining=where["source"])
    ideal, bound = result.ideal_s, result.bound_s
    overrun = sum(e.overrun_s for e in m.events) + sum(r.overrun_s for r in m.recoveries)
    report.update(
        ideal_mpph=round(3600.0 / ideal, 2) if ideal and not math.isnan(ideal) else None,
        ideal_cycle_s=None if math.isnan(ideal) else round(ideal, 4),
        bound_mpph=round(3600.0 / bound, 2) if bound and not math.isnan(bound) else None,
        bound_cycle_s=None if math.isnan(bound) else round(bound, 4),
        wall_time_s=round(wall_s, 2),
        sim_per_wall=round(m.cell_time_s / wall_s, 3) if wall_s > 0 else None,
        proposer=proposer_label(cfg, result.proposer),
        seed=cfg.seed,
        object_set=cfg.scene.object_set,
        stop_reason=stop_reason,
        error=error,
        recording=str(recording) if recording else None,
        compute_clock=cfg.compute.clock,
        perception_measured_s=round(sum(e.perception_measured_s for e in [*m.events, *m.recoveries]), 4),
        planning_measured_s=round(sum(e.planning_measured_s for e in [*m.events, *m.recoveries]), 4),
        compute_overrun_s=round(overrun, 4),
        mpph_with_overrun=round(mpph(m.successes, m.cell_time_s + overrun), 2),
        mpph_measured_compute=round(mpph(m.successes, m.cell_time_s + overrun - result.unused_s), 2),
        compute_slot_s=round(perception_budget_s(cfg, result.proposer), 4),
        compute_slot_source=compute_slot_source(cfg),
        reflex_switches=result.reflex_switches,
        reflex_switches_unsettled=result.reflex_unsettled,
        picks=[e.to_dict() for e in m.events],
        recovery_actions=[r.to_dict() for r in m.recoveries],
        objects_left=result.objects_left,
        left_where=result.left_where,
        drops=result.drops,
        dropped_by=by_cause(result.drops),
        config=cfg.model_dump(mode="json"),
        sensor={"model": cfg.camera.sensor.model, "calibration": describe_error(result.camera_error)},
    )
    return EpisodeReport(**report).to_json()


def run_episode(cfg: Config, out_dir: Path | None = None, record: bool = True, gui: bool = False, show=None):
    """Run until a stop rule fires, Ctrl-C or SIGTERM; returns the report, also written to out_dir/report.json.

    The report is written whatever ended the episode, a crash included (stop_reason "error", with the
    error), and falls back to another path when out_dir cannot take it; `report["report_path"]` says where
    it went. A crash is re-raised after the report is saved.
    """
    out_dir = Path(out_dir) if out_dir else default_out_dir()
    with outdir.claim(out_dir):
        return _run_claimed(cfg, out_dir, record, gui, show)


def _run_claimed(cfg: Config, out_dir: Path, record: bool, gui: bool, show) -> dict:
    recorder = None
    t0 = time.perf_counter()
    try:
        proposer = make_proposer_from(cfg)
        if record:
            from binpick.observe.recording import RerunRecorder

            recorder = RerunRecorder(out_dir / "run.rrd")
        cell = Cell(cfg, proposer, observers=[recorder, show], gui=gui)
    except BaseException as exc:
        previous = set_stop_handler(signal.SIG_IGN)  # the clean-up is not interrupted again
        try:
            if recorder is not None:
                recorder.discard()  # a run that never started leaves no recording behind
        finally:
            restore_stop_handlers(previous)
        if isinstance(exc, Terminated):
            raise Terminated(f"while setting up, before the first pick: no picks, so no report ({out_dir})") from None
        raise
    stop_reason, error, crash = "interrupted", None, None
    with _StopFlag() as stop:
        try:
            stop_reason = cell.run(should_stop=stop)
        except KeyboardInterrupt:
            stop_reason = "interrupted"
        except Terminated:
            stop_reason = "terminated"
        except Exception as exc:  # noqa: BLE001  (recorded as what it is, then re-raised)
            stop_reason, error, crash = "error", one_line(exc), exc
        finally:
            set_stop_handler(signal.SIG_IGN)  # saving what was done is not interrupted again
            stop.hold()
            if show is not None:
                show.stop()
        result = cell.result(watched=recorder)
        report = build_report(
            result, cfg, stop_reason, time.perf_counter() - t0, recorder.path if recorder else None, error
        )
        problems, close_s = [], 0.0
        if recorder is not None:
            t_close = time.perf_counter()
            problem = recorder.close()
            close_s = time.perf_counter() - t_close
            if problem:
                problems.append(problem)
                report["recording"] = None
        report["timing"] = timing(result, t0, close_s)
        where, problem = outdir.save_report(out_dir / "report.json", report)
        cell.close()
    report["report_path"] = str(where) if where else None
    if problem:
        problems.append(problem + (f"; the report went to {where}" if where else "; the report went to stdout"))
    if isinstance(crash, BinpickError):  # e.g. a policy server that stopped answering: say where the picks are
        raise BinpickError(f"{crash}; the picks so far are in {where or 'the report printed above'}", report=report)
    if crash is not None:
        raise crash
    if problems:
        raise BinpickError("; ".join(problems), report=report)
    return report


__all__ = ["run_episode", "build_report", "REPORT_KEYS"]
