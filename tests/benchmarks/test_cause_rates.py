"""benchmarks.diagnostics.cause_rates: causes per 100 attempts and the first-try/retry split, on made-up episodes."""

from benchmarks.diagnostics.cause_rates import CONE, tables, tally


def _pick(part, outcome="success", cause=None, kind="attempt"):
    return {"kind": kind, "object": part, "outcome": outcome, "cause": cause}


def _episode():
    """Part a slips twice and is then delivered; b fails once by a reflex and is delivered; c goes first time; one
    look that found nothing counts as no attempt."""
    picks = [_pick("a", "failure", CONE), _pick("b", "failure", "collision reflex"), _pick("c")]
    picks += [_pick("a", "failure", CONE), _pick("x", "failure", kind="look"), _pick("a"), _pick("b")]
    return {"picks": picks}


def test_causes_count_failed_attempts_and_the_split_follows_each_part():
    causes, split, attempts = tally([_episode()])
    assert attempts == 6
    assert causes == {CONE: 2, "collision reflex": 1}
    assert split[("first", "cone slip")] == 1 and split[("first", "other failure")] == 1
    assert split[("first", "delivered")] == 1  # c
    assert split[("after a cone slip", "cone slip")] == 1 and split[("after a cone slip", "delivered")] == 1
    assert split[("after a failure", "delivered")] == 1  # b, after its reflex


def test_the_table_gives_rates_per_100_attempts_side_by_side():
    lines = tables({"one": [_episode()], "two": [_episode(), _episode()]})
    cone = next(line for line in lines if line.startswith(f"| {CONE} |"))
    assert cone == f"| {CONE} | 33.3 (2) | 33.3 (4) |"
    assert "| one | after a cone slip | 2 | 1 (0.500) | 1 (0.500) | 0 (0.000) |" in lines


def test_a_directory_without_reports_is_one_line_and_status_2(tmp_path, capsys):
    import pytest

    from benchmarks.diagnostics.cause_rates import main

    with pytest.raises(SystemExit) as stop:
        main([f"none={tmp_path}"])
    assert stop.value.code == 2
    assert capsys.readouterr().err.strip() == f"cause_rates: no report.json under {tmp_path}"
