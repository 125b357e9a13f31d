"""Executor.arrive: the guarded descent's one arrival. Wherever the press guard fires, on a leg or while the arm
settles at the last target, the arm holds where it stopped, so the close that follows does not push on."""

import numpy as np
import pytest
from _helpers import FakeWorld

from binpick.cell.clock import Clock
from binpick.cell.executor import Executor
from binpick.config import load_config
from binpick.planning.motion import Limits

STOP_RAD = 0.02  # joint 0 meets a rigid part here
STIFF_N_PER_RAD = 1.0e5


class BlockedRobot:
    """Goes where it is commanded, except that joint 0 stops at STOP_RAD; the hand then feels a press along -z in
    proportion to how far the command lies past the stop."""

    n = 7

    def __init__(self):
        self._q, self._cmd, self.commands = np.zeros(self.n), np.zeros(self.n), []

    def command(self, q, dq):
        self._cmd = np.array(q, dtype=float)
        self.commands.append(self._cmd.copy())
        self._q = self._cmd.copy()
        self._q[0] = min(self._q[0], STOP_RAD)

    def q(self):
        return self._q.copy()

    def dq(self):
        return np.zeros(self.n)

    def external_force(self):
        return np.array([0.0, 0.0, STIFF_N_PER_RAD * max(0.0, self._cmd[0] - STOP_RAD)])


class FakeWorkcell:
    def __init__(self, cfg):
        self.cfg, self.robot = cfg, BlockedRobot()


def _limits() -> Limits:
    return Limits(np.full(7, 0.5), np.full(7, 2.0), np.full(7, 20.0))


@pytest.fixture()
def ex():
    cfg = load_config()
    assert cfg.motion.guard_force_n is not None
    return Executor(FakeWorkcell(cfg), Clock(FakeWorld(1.0 / 240.0), "budget"))


def _goal(past_rad: float) -> np.ndarray:
    q = np.zeros(7)
    q[0] = STOP_RAD + past_rad
    return q


def test_a_press_on_a_leg_stops_the_arm_and_it_holds_where_it_stopped(ex):
    approach = np.array([0.0, 0.0, -1.0])
    assert not ex.arrive([(_goal(0.05), np.zeros(7), _limits())], approach)
    assert ex.q_target[0] == pytest.approx(STOP_RAD)
    assert ex.robot.commands[-1][0] == pytest.approx(STOP_RAD)


def test_a_press_while_settling_holds_where_the_arm_stopped_not_at_the_target(ex, monkeypatch):
    """The legs run out without a press (a tracking arm lags its reference) and the settle at the target meets the
    part: before arrive, the settle left its target at the grasp and the close pushed on toward it."""
    approach = np.array([0.0, 0.0, -1.0])
    monkeypatch.setattr(ex, "through", lambda legs, start=None, until=None, guard_all=False: (None, None, None))
    goal = _goal(0.01)  # 1000 N past the stop: the guard's 50 N fires on the settle's first steps
    assert not ex.arrive([(goal, np.zeros(7), _limits())], approach)
    assert ex.q_target[0] == pytest.approx(STOP_RAD) and not np.allclose(ex.q_target, goal)
    assert ex.robot.commands[-1][0] == pytest.approx(STOP_RAD)


def test_free_of_contact_it_arrives_at_the_last_target(ex):
    approach = np.array([0.0, 0.0, -1.0])
    goal = _goal(-0.015)
    assert ex.arrive([(goal, np.zeros(7), _limits())], approach)
    np.testing.assert_allclose(ex.q_target, goal)
