"""The collision reflex monitor (binpick/cell/reflex.py): trips on a held force, not on one step's spike."""

import numpy as np
import pytest

from binpick.cell.reflex import Monitor, Reflex
from binpick.description.hardware import ReflexConfig

DT = 1 / 240


class FakeRobot:
    def __init__(self, forces):
        self.forces = iter(forces)

    def external_force(self):
        return np.array([0.0, 0.0, next(self.forces)])


def run(monitor, n):
    for _ in range(n):
        monitor()


def test_a_held_press_over_the_threshold_trips_it():
    m = Monitor(FakeRobot([5, 30, 30, 30]), ReflexConfig(), DT)  # 8 ms: two steps
    m.start()
    m.stage = "close"
    with pytest.raises(Reflex) as stop:
        run(m, 4)
    assert stop.value.force_n == 30 and stop.value.stage == "close" and stop.value.threshold_n == 20
    assert m.peak_n == 30 and m.pressed_n == 30


def test_the_held_force_is_kept_for_each_stage_the_cycle_names():
    m = Monitor(FakeRobot([60, 60, 60, 5, 90, 90, 90]), ReflexConfig(enabled=False), DT)
    m.start()
    m.stage = "descent"
    run(m, 4)
    m.stage = "close"
    run(m, 3)
    assert m.pressed_by_stage == {"descent": 60, "close": 90} and m.pressed_n == 90
    m.start()
    assert m.pressed_by_stage == {}


def test_one_step_spike_does_not_trip_it_but_is_the_peak():
    m = Monitor(FakeRobot([5, 80, 5, 5]), ReflexConfig(), DT)
    m.start()
    run(m, 4)
    assert m.peak_n == 80 and m.pressed_n == 5


def test_disarmed_or_disabled_it_records_without_stopping():
    m = Monitor(FakeRobot([50] * 6), ReflexConfig(enabled=False), DT)
    m.start()
    run(m, 6)
    assert m.pressed_n == 50
    m = Monitor(FakeRobot([50] * 6), ReflexConfig(), DT)
    m.start()
    m.disarm()
    run(m, 6)
    assert m.peak_n == 50
    m.stop()
    m()  # stopped: not even read (the fake would run dry)


def test_the_integrators_thresholds_are_the_default():
    cfg = ReflexConfig()
    assert (cfg.free_n, cfg.contact_n) == (20.0, 100.0)
    assert cfg.threshold_n("free") == 20.0 and cfg.threshold_n("contact") == 100.0


class FakeExecutor:
    def __init__(self, still: bool):
        self.still, self.held = still, []

    def come_to_rest(self, still_rad_s, max_s):
        return self.still

    def hold(self, seconds):
        self.held.append(seconds)


def test_the_contact_threshold_bears_what_the_free_one_stops():
    m = Monitor(FakeRobot([60] * 8), ReflexConfig(switch_s=0.05), DT)
    m.start()
    ex = FakeExecutor(still=True)
    m.switch("contact", ex)
    run(m, 4)  # 60 N held: under 100 N
    assert m.pressed_n == 60 and ex.held == [0.05] and m.switches == 1
    m.switch("contact", ex)  # set already: no second switch, nothing paid
    assert ex.held == [0.05]
    m.switch("free", ex)
    with pytest.raises(Reflex) as stop:
        run(m, 4)
    assert stop.value.threshold_n == 20 and m.switches == 2


def test_it_holds_for_the_arm_to_rest_and_counts_a_switch_that_found_it_moving():
    m = Monitor(FakeRobot([]), ReflexConfig(switch_s=0.05), DT)
    ex = FakeExecutor(still=True)
    m.switch("contact", ex)
    assert m.unsettled == 0 and ex.held == [0.05]
    m.switch("free", FakeExecutor(still=False))
    assert m.phase == "free" and m.unsettled == 1 and m.switches == 2
    with pytest.raises(ValueError):
        m.switch("pressing", FakeExecutor(still=True))


@pytest.mark.parametrize("key", ["free_n", "contact_n"])
@pytest.mark.parametrize("value", [0, -5, 250, float("nan"), float("inf")])
def test_a_threshold_out_of_the_hardwares_range_is_refused(key, value):
    from pydantic import ValidationError

    with pytest.raises(ValidationError):
        ReflexConfig(**{key: value})
