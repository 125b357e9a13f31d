"""binpick bench: the suite's scenarios run for real (small piles here), bench.json, and --compare."""

import json
import math

import pytest

from binpick.cli import main
from binpick.core.errors import BinpickError
from binpick.experiments.bench import SCENARIOS, SUITE_VERSION, Scenario, load_bench, run_bench

FAKE = "_sweep_tasks:fake_episode"  # a stand-in episode: fast


def _small(n: int = 2) -> tuple[Scenario, ...]:
    """The suite's scenarios with n objects each, so that the test runs them in seconds."""
    return tuple(Scenario(s.name, s.description, (*s.settings, f"scene.objects={n}")) for s in SCENARIOS)


def test_the_suite_has_the_named_scenarios():
    names = {s.name for s in SCENARIOS}
    assert {"clutter", "test_split", "small_far", "packed", "primitives"} <= names


def test_a_quick_bench_writes_bench_json_with_every_scenario_and_intervals(tmp_path):
    out = tmp_path / "bench"
    # The episodes are stand-ins (the real ones run in the sweep tests): this checks the suite's shape and figures.
    bench = run_bench(out, proposer="analytic", quick=True, workers=2, scenarios=_small(), task=FAKE)
    on_disk = json.loads((out / "bench.json").read_text())
    assert on_disk["suite_version"] == SUITE_VERSION and on_disk["proposer"] == "analytic"
    assert on_disk["machine"]["cpu"] and len(on_disk["seeds"]) == 2
    assert len(on_disk["scenarios"]) >= 4
    for name, s in on_disk["scenarios"].items():
        assert s["episodes"] == 2, name
        for key in ("success", "clearance", "mpph"):
            stat = s[key]
            assert stat["lo"] <= stat["mean"] <= stat["hi"], (name, key, stat)
            assert not math.isnan(stat["mean"])
    assert bench["counts"]["error"] == 0
    # The same directory refuses another proposer rather than mixing its episodes in.
    with pytest.raises(BinpickError, match="other base settings"):
        run_bench(out, proposer="graspvdn", quick=True, workers=1, scenarios=_small(), task=FAKE)


def test_compare_tables_two_bench_files(tmp_path, capsys):
    for name, mpph in (("a", 500.0), ("b", 700.0)):
        stat = {"mean": 0.8, "lo": 0.7, "hi": 0.9}
        rate = {"mean": mpph, "lo": mpph - 50, "hi": mpph + 50}
        scen = {"clutter": {"success": stat, "clearance": stat, "mpph": rate}}
        bench = {"suite": "binpick-bench", "suite_version": "1", "proposer": name, "seeds": [1, 2], "scenarios": scen}
        (tmp_path / name).mkdir()
        (tmp_path / name / "bench.json").write_text(json.dumps(bench))
    code = main(["report", "--compare", str(tmp_path / "a"), str(tmp_path / "b" / "bench.json"),
                 "--out", str(tmp_path / "cmp")])  # fmt: skip
    assert code == 0
    text = (tmp_path / "cmp" / "compare.md").read_text()
    assert "500 [450, 550]" in text and "700 [650, 750]" in text
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 1000
    assert "clutter" in capsys.readouterr().out


def test_a_file_that_is_not_a_bench_is_one_clear_error(tmp_path):
    (tmp_path / "bench.json").write_text("{}")
    with pytest.raises(BinpickError, match="is not a bench.json"):
        load_bench(tmp_path)
    with pytest.raises(BinpickError, match="no bench.json"):
        load_bench(tmp_path / "nowhere")


def test_compare_flags_a_quick_bench_against_a_full_one(tmp_path, capsys):
    stat = {"mean": 0.8, "lo": 0.7, "hi": 0.9}
    for name, quick, seeds in (("q", True, [1000, 1001]), ("f", False, [1000, 1001, 1002, 1003, 1004])):
        scen = {"clutter": {"success": stat, "clearance": stat, "mpph": stat}}
        bench = {"suite": "binpick-bench", "suite_version": "1", "proposer": name, "seeds": seeds, "quick": quick,
                 "scenarios": scen}  # fmt: skip
        (tmp_path / name).mkdir()
        (tmp_path / name / "bench.json").write_text(json.dumps(bench))
    assert main(["report", "--compare", str(tmp_path / "q"), str(tmp_path / "f"), "--out", str(tmp_path / "c")]) == 0
    warned = capsys.readouterr().err
    assert "A is a quick (2 seeds) bench and B a full (5 seeds) one" in warned
    assert "not comparable" in (tmp_path / "c" / "compare.md").read_text()


def _mangled(tmp_path, change) -> str:
    from pathlib import Path

    records = Path(__file__).resolve().parents[2] / "records"
    bench = json.loads((records / "results" / "bench_analytic.json").read_text())
    first = next(iter(bench["scenarios"]))
    change(bench, first)
    path = tmp_path / "mangled.json"
    path.write_text(json.dumps(bench))
    return str(path)


@pytest.mark.parametrize(
    "change, said",
    [
        (lambda b, f: b.update(scenarios=list(b["scenarios"].values())), "scenarios: Input should be a valid dict"),
        (lambda b, f: b["scenarios"].update({f: None}), f"scenarios.{SCENARIOS[0].name}"),
        (lambda b, f: b["scenarios"][f].update(mpph="fast"), "mpph"),
        (lambda b, f: b["scenarios"][f]["mpph"].update(mean="fast"), "mpph.mean"),
        (lambda b, f: b.pop("proposer"), "proposer: Field required"),
        (lambda b, f: b["scenarios"][f]["mpph"].update(mean=1e308, lo=-1e308), "not an interval of a figure"),
        (lambda b, f: b["scenarios"][f]["success"].update(mean=7.5, hi=8.0), "success 7.5 is more than any cell"),
        (lambda b, f: b["scenarios"][f]["mpph"].update(mean=1e308, hi=1e308), "more than any cell gives"),
    ],
)
def test_compare_refuses_a_bench_json_of_the_wrong_shape_in_one_line(tmp_path, capsys, change, said):
    good = "records/results/bench_analytic.json"
    assert main(["report", "--compare", good, _mangled(tmp_path, change), "--out", str(tmp_path / "cmp")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not a bench.json binpick wrote" in err and said in err, err
