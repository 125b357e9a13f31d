"""motion.withdraw_short_m: where the guarded descent stops well short of the grasp, the cell withdraws unclosed."""

import numpy as np
import pytest

from binpick.cell import Cell
from binpick.cell.cycle import stopped_short_m
from binpick.config import load_config
from binpick.experiments.runner import make_proposer_from


def _stopped_at_the_pre_grasp(overrides):
    """One attempt whose descent 'stops' at the pre-grasp: the approach is cut short there, as a guard would."""
    cfg = load_config(overrides=["scene.objects=3", "scene.object_set=procedural", "seed=2",
                                 "perception.proposer=analytic", "recovery.enabled=false", *overrides])  # fmt: skip
    cell = Cell(cfg, make_proposer_from(cfg))

    def approach(chosen, looks, look=True):
        cell.executor.move(chosen.q_pre, cell.moves.slow)
        return False, chosen

    cell.looks.approach = approach
    try:
        cell.look()
        ev = cell.attempt()
        return ev, cell.planner.near_failure(np.asarray(ev.grasp["position_m"]))
    finally:
        cell.close()


def test_a_descent_stopped_short_is_withdrawn_unclosed_and_its_spot_remembered():
    ev, remembered = _stopped_at_the_pre_grasp(["motion.withdraw_short_m=0.02"])
    assert ev.executed and ev.outcome == "failure" and ev.reason == "collision"
    assert "withdrawn unclosed" in ev.detail and ev.closed_width_m is None
    assert remembered


def test_without_the_setting_the_cell_closes_where_the_descent_stopped():
    ev, _ = _stopped_at_the_pre_grasp([])
    assert ev.executed and ev.closed_width_m is not None and "withdrawn" not in (ev.detail or "")


@pytest.mark.parametrize("above_m", [0.0, 0.03])
def test_stopped_short_reads_the_tcp_along_the_approach(above_m):
    from types import SimpleNamespace

    cfg = load_config(overrides=["scene.objects=1", "scene.object_set=procedural"])
    cell = Cell(cfg, make_proposer_from(cfg))
    try:
        wc = cell.workcell
        T = np.linalg.inv(wc.base_from_world) @ wc.chain.fk(wc.robot.q())
        approach = T[:3, 2]
        chosen = SimpleNamespace(grasp=SimpleNamespace(position=T[:3, 3] + above_m * approach), rotation=T[:3, :3])
        assert stopped_short_m(wc, chosen) == pytest.approx(above_m, abs=1e-9)
    finally:
        cell.close()
