import pytest

from binpick.observe.metrics import EpisodeMetrics, PickEvent, mpph

GRASP = {"position_m": [0.5, 0.0, 0.05]}


def _event(i, outcome, reason, start, end, grasp=GRASP, **phases):
    return PickEvent(i, outcome, reason, start, end, phases_s=phases, grasp=grasp)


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


def test_empty_looks_are_not_attempts_and_recoveries_cost_cell_time():
    from binpick.observe.metrics import Recovery

    m = EpisodeMetrics(objects=3)
    m.add(_event(0, "success", None, 0.0, 5.0, motion=5.0))
    m.add(_event(1, "failure", "no_grasp", 5.0, 5.5, grasp=None, perception=0.5))  # a look that found nothing
    m.recoveries.append(Recovery(0, "closer_look", "no_grasp", 5.5, 7.5, found=True, next_pick="success"))
    m.add(_event(2, "success", None, 7.5, 12.0, motion=4.5))
    s = m.summary(delivered=2, dropped=0, remaining=1)
    assert s["attempts"] == 2 and s["empty_looks"] == 1 and s["success_rate"] == 1.0
    assert s["sim_time_s"] == pytest.approx(12.0)  # the look and the recovery are paid for
    assert s["mpph"] == pytest.approx(3600 * 2 / 12.0, abs=0.01)
    assert s["cycle_breakdown_s"]["recovery"] == pytest.approx(2.0)
    assert s["recoveries"]["closer_look"] == {"count": 1, "found": 1, "picks": 1, "delivered": 1, "time_s": 2.0}
    assert s["recoveries"]["disturb"]["count"] == 0
    assert "no_grasp" not in s["failures"] and s["empty_looks_by"] == {"no_grasp": 1, "unreachable": 0}
    assert [e.to_dict()["kind"] for e in m.events] == ["attempt", "look", "attempt"]


def test_the_summary_table_names_looks_apart_from_failed_attempts():
    from rich.console import Console

    from binpick.observe.display import summary_table

    m = EpisodeMetrics(objects=3)
    m.add(_event(0, "failure", "slipped", 0.0, 5.0, motion=5.0))
    m.add(_event(1, "failure", "no_grasp", 5.0, 5.5, grasp=None, perception=0.5))
    m.add(_event(2, "failure", "unreachable", 5.5, 6.0, grasp=None, perception=0.5))
    report = m.summary(delivered=0, dropped=0, remaining=3) | dict(
        proposer="p", seed=0, ideal_mpph=None, bound_mpph=None, wall_time_s=1.0, stop_reason="stuck"
    )
    console = Console(width=200, record=True)
    console.print(summary_table(report))
    text = console.export_text()
    assert "looks that found nothing" in text
    assert "2  (no grasp 1, none reachable 1)" in text
    assert "failed attempts: slipped" in text and "no_grasp" not in text and "unreachable" not in text


def test_the_live_line_shows_the_running_mpph_through_recovery():
    from types import SimpleNamespace

    from rich.console import Console

    from binpick.observe.display import LiveProgress
    from binpick.observe.events import EpisodeStarted, PickDone, RecoveryDone
    from binpick.observe.metrics import Recovery

    live = LiveProgress(Console(file=open("/dev/null", "w"), width=200))
    live.notify(EpisodeStarted(0.0, SimpleNamespace(objects=[1, 2, 3])))
    live.notify(PickDone(5.0, _event(0, "success", None, 0.0, 5.0, motion=5.0)))
    assert "MPPH 720" in live.progress.tasks[0].fields["stats"]
    live.notify(PickDone(5.5, _event(1, "failure", "no_grasp", 5.0, 6.0, grasp=None, perception=1.0)))
    assert (
        "MPPH 600" in live.progress.tasks[0].fields["stats"]
        and "a look found nothing" in live.progress.tasks[0].fields["stats"]
    )
    live.notify(RecoveryDone(10.0, Recovery(0, "disturb", "no_grasp", 6.0, 10.0, moved=True)))
    stats = live.progress.tasks[0].fields["stats"]
    assert "MPPH 360" in stats and "recovering: disturb" in stats  # 1 pick in 10 s, as the report will say
    live.stop()


def test_the_live_line_fits_an_80_column_terminal():
    from types import SimpleNamespace

    from rich.console import Console

    from binpick.observe.display import LiveProgress
    from binpick.observe.events import EpisodeStarted, PickDone

    live = LiveProgress(Console(file=open("/dev/null", "w")))
    live.notify(EpisodeStarted(0.0, SimpleNamespace(objects=list(range(30)))))
    for k in range(130):  # three-digit attempts, a four-digit MPPH, the longest reason
        live.notify(PickDone(k + 1.0, _event(k, "failure", "empty_grasp", k, k + 0.1, motion=0.1)))
    live.notify(PickDone(131.0, _event(130, "success", None, 130.0, 130.1, motion=0.1)))
    live.stop()
    terminal = Console(width=80, record=True, file=open("/dev/null", "w"))
    terminal.print(live.progress.make_tasks_table(live.progress.tasks))
    (line,) = terminal.export_text().splitlines()
    assert "…" not in line and "131 tries" in line and "empty" not in line and line.rstrip().endswith("0:00:00"), line


def test_unknown_reason_is_rejected():
    with pytest.raises(ValueError):
        PickEvent(0, "failure", "bad luck", 0.0, 1.0)
