"""The pick cycle's arithmetic and judgement without a simulator: the clock, compute charging, how an
attempt's outcome is classified, and the stop rules."""

import numpy as np
import pytest
from _helpers import FakeWorld

from binpick.cell import stop_rule
from binpick.cell.clock import Clock
from binpick.cell.executor import Executor
from binpick.cell.referee import lift_failure
from binpick.cell.referee.judge import transfer_failure
from binpick.config import load_config
from binpick.observe.metrics import PickEvent


class FakeRobot:
    n = 7

    def __init__(self):
        self.commands = []

    def command(self, q, dq):
        self.commands.append((np.array(q), np.array(dq)))


class FakeWorkcell:
    def __init__(self, cfg):
        self.cfg, self.robot = cfg, FakeRobot()


def _event():
    return PickEvent(0, "failure", "no_grasp", 0.0, 0.0)


@pytest.mark.parametrize(
    "held_at_close, held_after_lift, collision, reason",
    [
        (True, True, False, None),
        (True, True, True, None),  # a brush with the tote that still lifted the object is no failure
        (True, False, False, "slipped"),
        (True, False, True, "slipped"),
        (False, False, True, "collision"),
        (False, False, False, "empty_grasp"),
    ],
)
def test_lift_judgement(held_at_close, held_after_lift, collision, reason):
    assert lift_failure(held_at_close, held_after_lift, collision) == reason


@pytest.mark.parametrize(
    "held_at_release, delivered, result",
    [
        (True, True, None),
        (False, True, None),  # dropped on the way, but it fell into the destination: it counts
        (True, False, ("missed_destination", "came to rest outside the destination")),
        (False, False, ("slipped", "lost during transfer")),
    ],
)
def test_transfer_judgement(held_at_release, delivered, result):
    assert transfer_failure(held_at_release, delivered) == result


def test_the_clock_bills_each_step_to_the_open_phase_only_during_an_attempt():
    world = FakeWorld()
    clock = Clock(world, "budget")
    with clock.phase("motion"):
        clock.step(5)  # before any attempt: time passes, nothing is billed
    ev = _event()
    with clock.attempt(ev):
        with clock.phase("motion"):
            clock.step(3)
            with clock.phase("gripper"):
                clock.step(2)
            clock.step(1)
        clock.step(4)  # no phase open: not billed
    clock.step(2)
    assert ev.phases_s == pytest.approx({"motion": 0.04, "gripper": 0.02})
    assert clock.now_s == pytest.approx(0.17)
    assert clock.ledger is None and clock.current is None


def test_ticks_fire_every_tenth_of_a_second_of_physics():
    world, ticks = FakeWorld(), []
    clock = Clock(world, "budget", on_tick=lambda: ticks.append(world.sim_time_s))
    clock.step(35)
    assert ticks[0] == pytest.approx(0.01) and len(ticks) == 4
    assert all(0.1 - 1e-9 <= b - a <= 0.1 + 0.01 + 1e-9 for a, b in zip(ticks, ticks[1:]))


def test_budget_clock_steps_the_slot_and_records_an_overrun_without_charging_it():
    cfg = load_config()
    world = FakeWorld()
    clock = Clock(world, "budget")
    ex = Executor(FakeWorkcell(cfg), clock)
    ev = _event()
    with clock.attempt(ev), clock.phase("perception"):
        ex.charge(measured_s=0.05, budget_s=0.1)  # under budget: the slot, exactly
        ex.charge(measured_s=0.25, budget_s=0.1)  # over: the slot, and 0.15 s recorded as overrun
    assert world.steps == 20
    assert ev.phases_s == pytest.approx({"perception": 0.2})
    assert ev.overrun_s == pytest.approx(0.15)
    assert clock.now_s == pytest.approx(0.2)
    assert all(np.all(dq == 0) for _, dq in ex.robot.commands)  # the arm holds still through compute


def test_measured_clock_freezes_the_world_and_charges_what_was_measured():
    cfg = load_config(overrides=["compute.clock=measured"])
    world = FakeWorld()
    clock = Clock(world, "measured")
    ex = Executor(FakeWorkcell(cfg), clock)
    ev = _event()
    with clock.attempt(ev), clock.phase("planning"):
        ex.charge(measured_s=0.25, budget_s=0.1)
    assert world.steps == 0
    assert ev.phases_s == pytest.approx({"planning": 0.25}) and ev.overrun_s == 0
    assert clock.now_s == pytest.approx(0.25)


def test_compute_on_the_move_steps_the_measured_time_with_the_measured_clock():
    assert Clock(FakeWorld(), "measured").split_moving(0.07, 0.1) == (0.07, 0.0)
    assert Clock(FakeWorld(), "budget").split_moving(0.07, 0.1) == pytest.approx((0.1, -0.03))


def test_stop_rules_in_order():
    cfg = load_config(
        overrides=["episode.max_consecutive_failures=3", "episode.time_budget_s=100", "recovery.enabled=false"]
    )
    assert stop_rule(True, 5, 500.0, cfg, True) == "source_empty"
    assert stop_rule(False, 3, 500.0, cfg, True) == "consecutive_failures"
    assert stop_rule(False, 2, 100.0, cfg, True) == "time_budget"
    assert stop_rule(False, 2, 99.0, cfg, True) == "interrupted"
    assert stop_rule(False, 2, 99.0, cfg, False) is None
    ladder = cfg.model_copy(update={"recovery": cfg.recovery.model_copy(update={"enabled": True})})
    assert stop_rule(False, 9, 99.0, ladder, False) is None  # the ladder, not a failure streak, says stuck
