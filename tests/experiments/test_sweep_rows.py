"""A sweep's table keeps only rows that could be an episode's: finite figures, shares within 0-1 (issue 46)."""

import json

import pytest

from binpick.experiments.sweep import load_rows

ROW = {"key": "c|0", "config": "c", "seed": 0, "status": "ok", "dir": "c/seed_0", "objects": 2, "attempts": 2,
       "successes": 1, "success_rate": 0.5, "clearance": 0.5, "delivered": 1, "mpph": 300.0,
       "failures": {"slipped": 1}, "cycle_breakdown_s": {"motion": 10.0}}  # fmt: skip


@pytest.mark.parametrize(
    "change, said",
    [
        ({"mpph": float("nan")}, "mpph nan: not a possible figure"),
        ({"success_rate": float("inf")}, "success_rate inf: not a possible figure"),
        ({"success_rate": 5}, "success_rate 5: not a possible figure"),
        ({"clearance": 3, "mpph": -500}, "clearance 3, mpph -500: not a possible figure"),
        ({"successes": 3}, "more successes than attempts"),
    ],
)
def test_a_row_with_an_impossible_figure_is_skipped_with_the_warning(tmp_path, capsys, change, said):
    good = dict(ROW, key="c|1", seed=1, dir="c/seed_1")
    lines = [json.dumps(good), json.dumps({**ROW, **change})]
    (tmp_path / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    assert list(load_rows(tmp_path)) == ["c|1"]
    err = capsys.readouterr().err
    assert "binpick: warning:" in err and "skipped line 2" in err and said in err, err
