"""A small real episode: physics, perception, planning, report and recording, end to end."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from binpick.cell.cycle_bounds import ideal_cycle_s
from binpick.config import load_config
from binpick.experiments.runner import REPORT_KEYS, run_episode
from binpick.experiments.schema import executed as is_executed

# Budgets far above the proposers' compute, so a loaded CI machine seldom overruns them; overruns are
# recorded, not charged, so the picks and the cell clock, hence MPPH, repeat exactly either way.
SMALL = [
    "scene.objects=4",
    "scene.object_set=procedural",
    "seed=1",
    "compute.perception_budget_s=1.0",
    "compute.planning_budget_s=1.0",
]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    report = run_episode(load_config(overrides=SMALL), out, record=True)
    return out, report


def test_small_episode_picks_and_reports(small_run):
    out, report = small_run
    assert report["successes"] >= 1
    for key in REPORT_KEYS:
        assert key in report, key
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["successes"] == report["successes"]
    assert set(report["cycle_breakdown_s"]) >= {"perception", "planning", "motion", "gripper"}
    assert len(report["picks"]) == report["attempts"] + report["empty_looks"]
    paid = sum(p["cycle_s"] for p in report["picks"]) + sum(r["duration_s"] for r in report["recovery_actions"])
    assert report["sim_time_s"] == pytest.approx(paid, abs=1e-3)
    assert report["ideal_mpph"] > report["mpph"] > 0
    for pick in report["picks"]:
        assert pick["outcome"] in ("success", "failure")
        assert (pick["reason"] is None) == (pick["outcome"] == "success")


def test_the_timing_adds_up_to_the_wall_time(small_run):
    """The report says where the wall time went, from the cell's own timers, and the parts add up."""
    out, report = small_run
    t = json.loads((out / "report.json").read_text())["timing"]
    parts = [t[k] for k in ("setup_s", "physics_s", "perception_s", "planning_s", "recording_s", "other_s")]
    assert all(v >= 0 for v in parts)
    assert t["physics_s"] > 0 and t["perception_s"] > 0 and t["recording_s"] > 0  # it recorded
    assert sum(parts) == pytest.approx(report["wall_time_s"], rel=0.05, abs=0.5)
    assert t["cpu_s"] > 0.5 * t["physics_s"]


def test_every_object_is_accounted_for(small_run):
    _, report = small_run
    assert report["delivered"] + report["dropped"] + report["remaining"] == report["objects"]
    assert report["delivered"] >= report["successes"]
    assert sorted(o["name"] for o in report["left_where"]) == report["objects_left"]
    assert len(report["left_where"]) == report["remaining"]


def test_parts_are_measured_by_their_meshes_where_they_lie():
    from binpick.cell.referee import Referee
    from binpick.cell.workcell import Workcell

    wc = Workcell(load_config(overrides=["scene.objects=6", "scene.object_set=random", "seed=3"]))
    referee = Referee(wc)
    try:
        floor = wc.source.center[2]
        lows = []
        for o in wc.objects:
            lo, hi = referee.bounds(o)
            box_lo, box_hi = (np.asarray(v) for v in wc.world.client.getAABB(o.body))
            assert np.all(box_lo <= lo + 1e-3) and np.all(hi <= box_hi + 1e-3)  # Bullet's box holds the mesh
            lows.append(lo[2] - floor)
        assert min(lows) == pytest.approx(0.0, abs=0.003)  # a part rests on the floor, not in it
        assert min(lows) > -0.003
    finally:
        wc.close()


def test_recording_verifies(small_run):
    out, report = small_run
    rrd = Path(report["recording"])
    assert rrd.is_file() and rrd.stat().st_size > 10_000
    rerun = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    result = subprocess.run([rerun, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_recording_holds_the_pick_log(small_run):
    from rerun.chunk import RrdReader

    _, report = small_run
    entities = {chunk.entity_path for chunk in RrdReader(report["recording"]).stream()}
    for needed in (
        "/picks",
        "/world/camera/image/rgb",
        "/world/camera/image/depth",
        "/metrics/mpph",
        "/world/grasp",
        "/perception/heatmap",
        "/perception/scalarmap",
    ):
        assert needed in entities, needed
    # Poses go out in batches of columns: every object and link still has one per tick (0.1 s of cell time).
    rows: dict[str, int] = {}
    for chunk in RrdReader(report["recording"]).stream():
        if chunk.entity_path.startswith(("/world/objects/", "/world/robot/")):
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    ticks = report["sim_time_s"] / 0.1
    objects = [e for e in rows if e.startswith("/world/objects/") and e.count("/") == 3]
    assert len(objects) == report["objects"]
    assert all(rows[e] >= 0.9 * ticks for e in objects)
    # The pick log names looks and attempts as the report counts them: a look that found nothing is no pick.
    texts = []
    for chunk in RrdReader(report["recording"]).stream():
        if chunk.entity_path == "/picks":
            texts += [t for row in chunk.to_record_batch().column("TextLog:text").to_pylist() for t in row or []]
    assert all(t.startswith(("attempt ", "look ", "recovery ")) for t in texts), texts
    assert sum(t.startswith("attempt ") for t in texts) == report["attempts"]
    assert sum(t.startswith("look ") for t in texts) == report["empty_looks"]
    assert [p["kind"] for p in report["picks"]].count("look") == report["empty_looks"]


def _comparable(report):
    # What the machine's speed may change: wall time and measured compute, hence overruns of the budget.
    measured = {"perception_measured_s", "planning_measured_s", "overrun_s"}
    skip = {"wall_time_s", "sim_per_wall", "recording", "report_path", "compute_overrun_s", "mpph_with_overrun"}
    skip |= {"mpph_measured_compute"}
    skip |= {"timing"}  # where the wall time went
    out = {k: v for k, v in report.items() if k not in skip | measured}
    for key in ("picks", "recovery_actions"):
        out[key] = [{k: v for k, v in p.items() if k not in measured} for p in report[key]]
    return out


def test_same_seed_same_report(tmp_path, small_run):
    _, first = small_run
    again = run_episode(load_config(overrides=SMALL), tmp_path, record=False)
    assert _comparable(again) == _comparable(first)


def test_accounting_counts_a_knocked_out_object_as_dropped():
    from binpick.cell import Cell
    from binpick.experiments.runner import make_proposer_from

    cfg = load_config(overrides=["scene.objects=2", "scene.object_set=procedural"])
    cell = Cell(cfg, make_proposer_from(cfg))
    body = cell.wc.objects[0].body
    cell.wc.world.client.resetBasePositionAndOrientation(body, [0.0, -0.6, 0.1], [0, 0, 0, 1])
    cell.wc.world.step(240)
    where = cell.referee.accounting()
    assert where == {"source": 1, "destination": 0, "dropped": 1}
    assert np.isfinite(ideal_cycle_s(cell.bounds))
    cell.close()


def test_small_episode_with_reperception_looks_again_on_the_move(tmp_path):
    """Re-perception on: every executed pick looked again on the way down, without stopping the arm, and
    the report says how far each look moved the grasp; the look's cost is charged to perception."""
    from rerun.chunk import RrdReader

    overrides = [*SMALL, "perception.reperceive.enabled=true", "recovery.enabled=false"]  # the looks, not the ladder
    report = run_episode(load_config(overrides=overrides), tmp_path, record=True)
    executed = [p for p in report["picks"] if is_executed(p)]
    assert executed and report["successes"] >= 1
    for pick in executed:
        if pick["reused_view"]:  # planned from the last pick's view: one frame at the pre-grasp, no looks
            assert pick["looks"] == [] and pick["phases_s"]["perception"] >= 0.03
            continue
        assert len(pick["looks"]) == 1
        look = pick["looks"][0]
        assert look["status"] in ("refined", "replanned", "kept")
        assert look["camera_speed_mps"] > 0.05  # captured while the arm was moving
        assert look["target"] in ("out of view", "in place", "moved or covered")
        if look["status"] == "refined":  # the target was found again among the new view's grasps
            assert look["detections"] >= 1
        assert look["moved_mm"] >= 0 and 0 <= look["moved_deg"] <= 90
        assert pick["refined"] == (look["status"] != "kept")
        assert pick["moved_mm"] == pytest.approx(look["moved_mm"], abs=0.11)
        # Inference slot + refinement slot on the move, plus the first look's frame latency and slot (that
        # look is the recovery action's time when a recovery rung found the grasp).
        first_look = 0.0 if pick["from_recovery"] else 0.03 + 1.0
        assert pick["phases_s"]["perception"] >= 1.0 + 0.05 + first_look
    entities = {chunk.entity_path for chunk in RrdReader(report["recording"]).stream()}
    for needed in ("/world/look/image/rgb", "/world/look/image/grasps", "/world/grasp_before", "/world/grasp"):
        assert needed in entities, needed


def test_reperception_stop_capture_brakes_and_looks_at_rest(tmp_path):
    overrides = [*SMALL, "scene.objects=2", "perception.reperceive.enabled=true", "perception.reperceive.capture=stop",
                 "recovery.enabled=false"]  # fmt: skip
    report = run_episode(load_config(overrides=overrides), tmp_path, record=False)
    looks = [look for p in report["picks"] for look in p["looks"]]
    assert looks and all(look["status"] in ("refined", "replanned", "kept") for look in looks)


def test_the_summary_says_where_the_objects_left_lie(small_run):
    from rich.console import Console

    from binpick.observe.display import summary_table

    _, report = small_run
    console = Console(record=True, width=120)
    console.print(summary_table(report))
    text = console.export_text()
    assert ("objects left" in text) == (report["remaining"] > 0)
    left = dict(report, left_where=[{"place": "corner"}, {"place": "corner"}, {"place": "wall"}])
    console.print(summary_table(left))
    assert "3: 2 in corners, 1 against a wall" in console.export_text()
    console.print(summary_table(dict(report, left_where=[{"place": "corner"}])))
    assert "1: 1 in a corner" in console.export_text()
