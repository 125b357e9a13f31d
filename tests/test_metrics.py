import pytest

from binpick.metrics import EpisodeMetrics, PickEvent, mpph


def _event(i, outcome, reason, start, end, **phases):
    return PickEvent(i, outcome, reason, start, end, phases_s=phases)


def test_mpph_is_successes_per_hour_of_cell_time():
    assert mpph(10, 3600.0) == pytest.approx(10.0)
    assert mpph(1, 6.0) == pytest.approx(600.0)
    assert mpph(3, 0.0) == 0.0


def test_summary_arithmetic():
    m = EpisodeMetrics(objects=4)
    m.add(_event(0, "success", None, 0.0, 5.0, motion=3.0, gripper=1.0, perception=0.5, planning=0.5))
    m.add(_event(1, "failure", "slipped", 5.0, 9.0, motion=3.0, gripper=1.0))
    m.add(_event(2, "success", None, 9.0, 15.0, motion=4.0, gripper=1.5, wait=0.5))
    s = m.summary(delivered=2, dropped=1, remaining=1)
    assert s["attempts"] == 3 and s["successes"] == 2
    assert s["success_rate"] == pytest.approx(2 / 3, abs=1e-4)
    assert s["clearance"] == pytest.approx(0.5)
    assert s["sim_time_s"] == pytest.approx(15.0)
    assert s["mpph"] == pytest.approx(3600 * 2 / 15.0, abs=0.01)
    assert s["cycle_breakdown_s"]["motion"] == pytest.approx(10.0)
    assert s["cycle_breakdown_s"]["wait"] == pytest.approx(0.5)
    assert s["failures"]["slipped"] == 1 and sum(s["failures"].values()) == 1


def test_unknown_reason_is_rejected():
    with pytest.raises(ValueError):
        PickEvent(0, "failure", "bad luck", 0.0, 1.0)
