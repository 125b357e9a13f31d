"""Executor.guarded and Executor.pressing: where the guard fires, the arm brakes to rest there. Before
Executor.stop, the arm was held at its own position, which settle() found reached at once, so the last command's
velocity stayed on: the arm ran on into what it met, and the next move set off with that velocity."""

import numpy as np
import pytest
from _helpers import FakeWorld

from binpick.cell.clock import Clock
from binpick.cell.executor import STOPPED_RAD_S, Executor
from binpick.config import load_config
from binpick.planning.motion import Limits

CONTACT_RAD = 0.15  # joint 0 meets a part here
GAIN_PER_S = 60.0  # the fake joint servo: velocity = commanded velocity + gain * position error


class World(FakeWorld):
    def __init__(self, dt):
        super().__init__(dt)
        self.robot = None

    def step(self):
        super().step()
        self.robot.advance(self.dt)


class ServoRobot:
    """A joint servo with velocity feed-forward: it moves at the commanded velocity plus a pull toward the
    commanded position. It feels a press once joint 0 passes CONTACT_RAD, but the part does not stop it."""

    n = 7

    def __init__(self):
        self._q, self._dq = np.zeros(self.n), np.zeros(self.n)
        self._cmd, self._cmd_dq = np.zeros(self.n), np.zeros(self.n)

    def command(self, q, dq):
        self._cmd, self._cmd_dq = np.array(q, dtype=float), np.array(dq, dtype=float)

    def advance(self, dt):
        self._dq = self._cmd_dq + GAIN_PER_S * (self._cmd - self._q)
        self._q = self._q + self._dq * dt

    def q(self):
        return self._q.copy()

    def dq(self):
        return self._dq.copy()

    def external_force(self):
        return np.array([0.0, 0.0, 200.0 if self._q[0] > CONTACT_RAD else 0.0])


class FakeWorkcell:
    def __init__(self, cfg):
        self.cfg, self.robot = cfg, ServoRobot()


@pytest.fixture()
def ex():
    cfg = load_config()
    world = World(1.0 / 240.0)
    wc = FakeWorkcell(cfg)
    world.robot = wc.robot
    return Executor(wc, Clock(world, "budget"))


def _limits() -> Limits:
    return Limits(np.full(7, 1.0), np.full(7, 10.0), np.full(7, 500.0))


def _goal() -> np.ndarray:
    q = np.zeros(7)
    q[0] = 0.5
    return q


def test_a_guarded_move_that_meets_something_ends_at_rest_where_the_guard_fired(ex):
    assert ex.guarded(_goal(), _limits(), guard_rad=1.0, force_n=50.0)
    assert np.max(np.abs(ex.robot.dq())) <= STOPPED_RAD_S
    assert ex.robot._cmd_dq == pytest.approx(np.zeros(7))
    assert ex.robot.q()[0] == pytest.approx(CONTACT_RAD, abs=0.02)  # stopped near the contact, not run on
    assert ex.q_target[0] < _goal()[0]


def test_a_pressing_stroke_that_is_resisted_ends_at_rest(ex, monkeypatch):
    monkeypatch.setattr(ex.wc, "chain", type("Chain", (), {"jacobian": lambda self, q: (None, np.zeros((6, 7)))})(),
                        raising=False)  # fmt: skip
    monkeypatch.setattr(ex.wc, "base_from_world", np.eye(4), raising=False)
    monkeypatch.setattr(ex.robot, "external_force", lambda: np.array([200.0 if ex.robot._q[0] > CONTACT_RAD else 0.0,
                                                                      0.0, 0.0]))  # fmt: skip
    assert ex.pressing(_goal(), _limits(), press_n=20.0, guard_rad=1.0, guard_n=50.0)
    assert np.max(np.abs(ex.robot.dq())) <= STOPPED_RAD_S
    assert ex.robot._cmd_dq == pytest.approx(np.zeros(7))
