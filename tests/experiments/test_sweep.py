"""binpick sweep: the grid, resuming, crashed workers, the Ray backend, and a real sweep with its report."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from binpick.core.errors import BinpickError
from binpick.experiments.sweep import SweepSpec, load_rows, parse_seeds, parse_sets, run_sweep

FAKE = "_sweep_tasks:fake_episode"


def test_seeds_and_sets_parse_into_a_grid():
    assert parse_seeds("0:4") == [0, 1, 2, 3]
    assert parse_seeds("3,5,8") == [3, 5, 8] and parse_seeds("7") == [7]
    with pytest.raises(BinpickError, match="expected A:B"):
        parse_seeds("a:b")
    base, grid = parse_sets(["motion.speed_frac=0.5,1.0", "scene.friction=0.6", "source.center_m=[0.5,0,0]"])
    assert base == ["scene.friction=0.6", "source.center_m=[0.5,0,0]"]  # a list value is one value
    assert grid == {"motion.speed_frac": ["0.5", "1.0"]}
    spec = SweepSpec(grid={"motion.speed_frac": ["0.5", "1.0"], "perception.modality": ["rgb", "depth"]}, seeds=[0, 1])
    episodes = spec.episodes()
    assert len(episodes) == 8 and len({e.key for e in episodes}) == 8
    assert episodes[0].config == "speed_frac=0.5_modality=rgb"
    assert spec.overrides_for(episodes[0])[-1] == "seed=0"


def test_named_variants_cross_the_grid_and_keep_their_settings():
    from binpick.experiments.sweep import parse_variants

    variants = parse_variants(["vdn=", "analytic=perception.proposer=analytic,scene.friction=0.6"])
    assert variants == {"vdn": [], "analytic": ["perception.proposer=analytic", "scene.friction=0.6"]}
    spec = SweepSpec(variants=variants, grid={"motion.speed_frac": ["0.5", "1.0"]}, seeds=[3])
    names = [e.config for e in spec.episodes()]
    assert names == ["vdn_speed_frac=0.5", "vdn_speed_frac=1.0", "analytic_speed_frac=0.5", "analytic_speed_frac=1.0"]
    last = spec.overrides_for(spec.episodes()[-1])
    assert last == ["perception.proposer=analytic", "scene.friction=0.6", "motion.speed_frac=1.0", "seed=3"]
    for bad in ("no_equals", "bad name=x=1", "v=notkeyvalue"):
        with pytest.raises(BinpickError, match="--variant"):
            parse_variants([bad])


def test_pile5_protocol_sets_rounds_of_five_ending_after_two_failures():
    spec = SweepSpec(seeds=[0], protocol="pile5")
    overrides = spec.overrides_for(spec.episodes()[0])
    assert "scene.objects=5" in overrides and "episode.max_consecutive_failures=2" in overrides


def _calls(out: Path) -> list[str]:
    log = out / "calls.log"
    return log.read_text().splitlines() if log.exists() else []


def test_a_rerun_skips_finished_episodes(tmp_path):
    out = tmp_path / "sweep"
    spec = SweepSpec(grid={"motion.speed_frac": ["0.5", "1.0"]}, seeds=[0, 1, 2], record=False)
    counts = run_sweep(spec, out, workers=2, task=FAKE)
    assert counts == {"skipped": 0, "ok": 6, "error": 0}
    rows = load_rows(out)
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows.values())
    assert len(_calls(out)) == 6
    again = run_sweep(spec, out, workers=2, task=FAKE)
    assert again == {"skipped": 6, "ok": 0, "error": 0}
    assert len(_calls(out)) == 6  # nothing ran twice
    bigger = SweepSpec(grid={"motion.speed_frac": ["0.5", "1.0"]}, seeds=[0, 1, 2, 3], record=False)
    assert run_sweep(bigger, out, workers=2, task=FAKE) == {"skipped": 6, "ok": 2, "error": 0}


def test_a_torn_last_line_is_ignored(tmp_path):
    out = tmp_path / "sweep"
    spec = SweepSpec(seeds=[0, 1], record=False)
    run_sweep(spec, out, workers=1, task=FAKE)
    with open(out / "episodes.jsonl", "a") as f:
        f.write('{"key": "default/seed_9", "sta')  # a run killed mid-write
    assert len(load_rows(out)) == 2


def test_a_killed_worker_loses_only_its_own_episode(tmp_path):
    out = tmp_path / "crash"
    spec = SweepSpec(seeds=[0, 1, 2, 3], record=False)
    counts = run_sweep(spec, out, workers=2, task=FAKE)
    assert counts["ok"] == 3 and counts["error"] == 1
    rows = load_rows(out)
    assert rows["default/seed_1"]["status"] == "error"
    assert "worker process died" in rows["default/seed_1"]["error"]
    assert all(rows[f"default/seed_{s}"]["status"] == "ok" for s in (0, 2, 3))
    # A rerun retries the lost episode only.
    assert run_sweep(spec, out, workers=2, task=FAKE) == {"skipped": 3, "ok": 0, "error": 1}


def test_an_episode_that_raises_is_recorded_with_its_message(tmp_path):
    out = tmp_path / "raise"
    counts = run_sweep(SweepSpec(seeds=[0, 1], record=False), out, workers=2, task=FAKE)
    assert counts == {"skipped": 0, "ok": 1, "error": 1}
    assert load_rows(out)["default/seed_1"]["error"] == "RuntimeError: episode blew up"


def test_a_sweep_refuses_a_directory_with_other_base_settings(tmp_path):
    out = tmp_path / "sweep"
    run_sweep(SweepSpec(seeds=[0], objects=5, record=False), out, workers=1, task=FAKE)
    with pytest.raises(BinpickError, match="other base settings"):
        run_sweep(SweepSpec(seeds=[0], objects=8, record=False), out, workers=1, task=FAKE)


def test_a_bad_grid_value_fails_before_any_episode_runs(tmp_path):
    with pytest.raises(BinpickError, match="motion.speed_frac"):
        run_sweep(SweepSpec(grid={"motion.speed_frac": ["0.5", "7"]}, seeds=[0]), tmp_path / "s", 1, task=FAKE)
    assert not (tmp_path / "s" / "episodes.jsonl").exists()


@pytest.mark.slow  # about 2 min: Ray's start-up dominates
def test_the_ray_backend_runs_the_same_sweep(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    spec = SweepSpec(grid={"motion.speed_frac": ["0.5", "1.0"]}, seeds=[0, 1], record=False)
    counts = run_sweep(spec, out, workers=2, ray="local", task=FAKE)
    assert counts == {"skipped": 0, "ok": 4, "error": 0}
    rows = load_rows(out)
    assert sorted(rows) == sorted(e.key for e in spec.episodes())
    assert rows["speed_frac=1.0/seed_1"]["mpph"] == 601.0


@pytest.fixture(scope="module")
def real_sweep(tmp_path_factory):
    """Two small real episodes on two workers, recorded, then reported."""
    from binpick.experiments.report import write

    out = tmp_path_factory.mktemp("real") / "sweep"
    spec = SweepSpec(
        objects=3,
        # No ladder: the sweep's files and pages are under test, and the stuck tail after the picks only costs time.
        base=[
            "scene.object_set=procedural",
            "compute.perception_budget_s=1.0",
            "compute.planning_budget_s=1.0",
            "recovery.enabled=false",
        ],  # fmt: skip
        grid={"motion.speed_frac": ["0.6", "1.0"]},
        seeds=[1],
    )
    counts = run_sweep(spec, out, workers=2)
    return out, counts, write(out)


def test_a_real_sweep_writes_reports_recordings_and_the_table(real_sweep):
    out, counts, _ = real_sweep
    assert counts == {"skipped": 0, "ok": 2, "error": 0}
    rows = load_rows(out)
    for row in rows.values():
        report = json.loads((out / row["dir"] / "report.json").read_text())
        assert (out / row["dir"] / "run.rrd").stat().st_size > 10_000
        assert row["successes"] == report["successes"] and row["mpph"] == report["mpph"]
        assert all("pile" in p for p in report["picks"])


def test_the_report_has_tables_and_plots(real_sweep):
    out, _, paths = real_sweep
    page = paths["html"].read_text()
    assert page.count("<img class='plot'") >= 5 and "data:image/png;base64," in page
    assert "speed_frac=0.6" in page and "speed_frac=1.0" in page
    md = paths["markdown"].read_text()
    assert "| configuration |" in md and "plots/mpph_success.png" in md
    assert (out / "plots" / "cycle_breakdown.png").stat().st_size > 5_000


def test_the_report_renders_in_headless_chromium(real_sweep, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (scripts/test.sh installs Debian's chromium where apt-get exists)")
    import cv2

    _, _, paths = real_sweep
    shot = tmp_path / "page.png"
    subprocess.run(
        [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
         "--window-size=1200,2400", f"--screenshot={shot}", paths["html"].as_uri()],
        capture_output=True, timeout=120, check=False,
    )  # fmt: skip
    image = cv2.imread(str(shot))
    assert image is not None, "chromium wrote no screenshot"
    # The plots are drawn: far more than the page's white and black text, coloured bars among them.
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    assert (hsv[..., 1] > 80).mean() > 0.01
