"""pick_classes' table of descents: arrived, or stopped by the guard so far short of the grasp."""

import json
from pathlib import Path

from benchmarks.diagnostics import pick_classes
from benchmarks.diagnostics.pick_classes import short_bin


def _pick(outcome="success", **kw):
    return {"kind": "attempt", "grasp": {"approach": [0, 0, -1]}, "outcome": outcome, "collision": False} | kw


def test_each_descent_falls_in_its_bin_and_older_reports_say_the_depth_was_not_recorded():
    assert short_bin(_pick(short_mm=None)) == "arrived"
    assert short_bin(_pick(collision=True, short_mm=None)) == "arrived"  # the arm touched the tote, yet arrived
    assert short_bin(_pick(collision=True, short_mm=4.0)) == "stopped 0-10 mm short"
    assert short_bin(_pick(collision=True, short_mm=25.0)) == "stopped 20-40 mm short"
    assert short_bin(_pick(collision=True, short_mm=61.0)) == "stopped 40 mm or more short"
    assert short_bin({**_pick(collision=True)}) == "stopped, depth not recorded"


def test_the_table_counts_success_reflexes_and_causes_per_bin(monkeypatch):
    beside = _pick(short_mm=None, outcome="failure", cause="closed beside the target")
    slip = _pick(collision=True, short_mm=30.0, outcome="failure", cause="outside the friction cone")
    reflex = _pick(collision=True, short_mm=32.0, outcome="failure", cause="collision reflex", reflex_n=120.0)
    picks = [_pick(short_mm=None), beside, slip, reflex]
    monkeypatch.setattr(pick_classes, "reports", lambda sweep: [{"picks": picks}])
    rows = pick_classes.stops("x", Path("unused"))
    assert rows[0] == "| x | arrived | 2 | 0.500 | 0 | closed beside the target 1 |"
    assert rows[1].startswith("| x | stopped 20-40 mm short | 2 | 0.000 | 1 | ")
    assert "outside the friction cone 1" in rows[1] and "collision reflex 1" in rows[1]


def _row(seed, successes, mpph, config="c"):
    return {"key": f"{config}/seed_{seed}", "seed": seed, "config": config, "status": "ok", "attempts": 10,
            "successes": successes, "clearance": 0.9, "mpph": mpph, "ideal_mpph": 900.0, "bound_mpph": 2000.0,
            "empty_looks": 2, "sim_time_s": 100.0, "cycle_breakdown_s": {"recovery": 10.0}}  # fmt: skip


def test_a_file_of_episode_rows_gives_the_targets_and_the_paired_figures(tmp_path):
    base, ours = tmp_path / "base.jsonl", tmp_path / "ours.jsonl"
    base.write_text("".join(json.dumps(_row(s, 8, 500.0)) + "\n" for s in (1, 2, 3)))
    ours.write_text("".join(json.dumps(_row(s, 9, 500.0 + 10 * s)) + "\n" for s in (1, 2, 3)))
    line = pick_classes.targets("ours", ours)
    assert line.startswith("| ours | 3 | 30 | 0.900 ") and line.endswith("| 0.167 | 0.100 |")  # 6 of 36; 30 of 300 s
    assert pick_classes.reports(ours) == [] and pick_classes.rungs("ours", ours) == []
    paired = pick_classes.paired("ours", ours, base)
    assert paired.startswith("| ours | 3 | +0.100 ") and "+20.0 ± " in paired


def test_a_rewritten_row_counts_once_and_the_newest_stands(tmp_path):
    ours = tmp_path / "ours.jsonl"
    ours.write_text("".join(json.dumps(_row(s, k, 500.0)) + "\n" for s, k in ((1, 2), (2, 8), (1, 9))))
    got = pick_classes.rows(ours)
    assert sorted((r["seed"], r["successes"]) for r in got) == [(1, 9), (2, 8)]


def test_each_attempt_is_told_what_the_one_before_on_the_same_part_did():
    high = _pick(outcome="failure", object="a", short_mm=25.0, collision=True)
    picks = [high, _pick(object="b"), _pick(outcome="failure", object="a"), _pick(object="a"), _pick(object="c")]
    got = [k for k, _ in pick_classes.before([{"picks": picks}])]
    assert got == ["first try on the part", "first try on the part", "after a stop 20 mm or more short",
                   "after another failure", "first try on the part"]  # fmt: skip
