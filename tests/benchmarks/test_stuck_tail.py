"""benchmarks.diagnostics.stuck_tail: the ladder's passes and the max_passes estimate, on a made-up episode."""

from benchmarks.diagnostics.stuck_tail import cut, pass_yield


def _pick(start, end, kind="attempt", outcome="success", felt=True):
    return {"start_s": start, "end_s": end, "kind": kind, "outcome": outcome, "felt_at_release": felt}


def _episode():
    """Two picks, two empty looks (each followed by a drag, which the report lists apart) and a pick, then three
    empty looks until the run ended."""
    looks = [_pick(t, t + 1, "look", "failure", False) for t in (10, 17, 29, 36, 43)]
    picks = [_pick(0, 5), _pick(5, 10), *looks[:2], _pick(24, 29), *looks[2:]]
    drags = [{"start_s": t + 1, "end_s": t + 6, "kind": "drag"} for t in (10, 17, 29, 36, 43)]
    return {"picks": picks, "recovery_actions": drags, "delivered": 3, "sim_time_s": 50.0, "objects": 5}


def test_a_cut_ends_the_episode_at_the_look_that_starts_the_pass_past_the_limit():
    report = _episode()
    assert cut(report, 8) == (3, 50.0)  # never past 3 passes in a row: the run as it was
    assert cut(report, 2) == (3, 44.0)  # the third pass in a row (at 43 s) is one too many
    assert cut(report, 1) == (2, 18.0)  # the second pass (at 17 s) ends it before the third pick


def test_each_pass_counts_the_felt_pick_that_followed_it_and_its_time():
    stat = pass_yield([_episode()])
    assert stat[1] == [2, 0, 7 + 7.0]  # 10 -> 17 s, then 29 -> 36 s, no pick
    assert stat[2] == [2, 1, 12 + 7.0]  # 17 s -> the pick's end at 29 s; 36 -> 43 s
    assert stat[3] == [1, 0, 7.0]  # 43 s -> the end
