"""The collision reflex monitor (binpick/cell/reflex.py): trips on a held force, not on one step's spike."""

import numpy as np
import pytest

from binpick.cell.reflex import Monitor, Reflex
from binpick.spec.hardware import ReflexConfig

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
    assert stop.value.force_n == 30 and stop.value.stage == "close"
    assert m.peak_n == 30 and m.pressed_n == 30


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


def test_libfranka_example_thresholds_are_the_default():
    assert ReflexConfig().force_n == 20.0
