"""pick_classes' table of descents: arrived, or stopped by the guard so far short of the grasp."""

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
