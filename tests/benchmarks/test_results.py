"""The README's headline table is the one benchmarks/results.py writes from the result files it names."""

import json
from pathlib import Path

from _helpers import benchmark

ROOT = Path(__file__).resolve().parents[2]


def test_the_readme_headline_equals_the_result_files():
    results = benchmark("results")
    readme = (ROOT / "README.md").read_text()
    block = readme.split(results.BEGIN, 1)[1].split(results.END, 1)[0]
    named = ROOT / "records" / "results" / "headline.json"
    assert str(named.relative_to(ROOT)) in block, "the table names its result file"
    headline = json.loads(named.read_text())
    table = [line for line in block.strip().splitlines() if line.startswith("|")]
    assert table == results.headline_table(headline)
    assert headline["commit"] in block
    for name in results.HEADLINE_NAMES:  # the rows hold what the episodes' reports said
        assert len(headline["rows"][name]) == len(results.REPORT_SEEDS)
        assert all(row["status"] == "ok" and row["objects"] == 30 for row in headline["rows"][name])


def test_every_result_in_docs_says_where_it_came_from():
    results_md = (ROOT / "docs" / "results.md").read_text()
    assert "Written by `python -m benchmarks.results" in results_md  # the command as it was run, at the head
    assert "min of wall time" in results_md
    for doc in sorted((ROOT / "docs").glob("*.md")):
        if doc.name != "results.md":  # every other file says at its head that the command did not write it
            assert "benchmarks.results" in "\n".join(doc.read_text().splitlines()[:8]), doc.name


def test_results_keeps_the_speed_block_that_speed_py_writes(tmp_path, monkeypatch):
    results = benchmark("results")
    speed = benchmark("speed")

    md = tmp_path / "results.md"
    md.write_text("# Results\n\nold tables\n")
    speed.write_block(md, ["| tree | x real time |", "|---|---|", "| this tree | 2.13 |"])
    speed.write_block(md, ["| tree | x real time |", "|---|---|", "| this tree | 2.50 |"])  # replaced, not added
    kept = results.kept_speed_bench(md)
    assert kept.count(speed.BEGIN) == 1 and "| this tree | 2.50 |" in kept and "2.13" not in kept
    assert results.kept_speed_bench(tmp_path / "missing.md") == ""
    block = (ROOT / "docs" / "results.md").read_text().split(speed.BEGIN, 1)[1].split(speed.END, 1)[0]
    assert "Baseline `" in block and "beside this tree `" in block  # the committed block names both commits


def test_the_speed_block_states_the_levers_agreement_beside_the_speed(monkeypatch):

    speed = benchmark("speed")

    found = speed.agreement(ROOT / "records" / "speed" / "levers4-7_400-419.json", "totes")
    assert found is not None and found["seeds"][0] == 400 and len(found["seeds"]) == 20
    (line,) = [x for x in speed.agreement_lines(found) if x]
    lever, full = found["lever"], found["full"]
    assert f"MPPH {lever['mpph']['mean']:.0f} against {full['mpph']['mean']:.0f}" in line
    assert ("each inside" in line) == all(lever["inside"].values())
    assert speed.agreement(ROOT / "records" / "speed" / "missing.json", "rigid") is None
    assert speed.agreement_lines(None) == []
    block = (ROOT / "docs" / "results.md").read_text().split(speed.BEGIN, 1)[1].split(speed.END, 1)[0]
    assert line in block  # the committed block carries it


def test_the_readme_speed_line_is_the_committed_speed_run(monkeypatch):

    speed = benchmark("speed")

    result = json.loads((ROOT / "records" / "results" / "speed_bench.json").read_text())
    readme = (ROOT / "README.md").read_text()
    line = readme.split("**Speed.**", 1)[1].split("\n\n", 1)[0].replace("\n", " ")
    s = {(label, kind): speed.summarise(result["rows"], label, kind) for label in ("baseline", "this tree")
         for kind in ("norec", "alone")}  # fmt: skip
    norec, alone = s[("this tree", "norec")], s[("this tree", "alone")]
    assert f"--baseline {result['commits']['baseline']}` at {result['commits']['this tree']}" in line
    assert f"{norec['real_time_x']:.2f}x real time two episodes at a time" in line
    assert f"{norec['real_time_x'] / s[('baseline', 'norec')]['real_time_x']:.2f}x the faithful cell" in line
    assert f"alone on one core {alone['real_time_x']:.2f}x" in line
    assert f"({alone['real_time_x'] / s[('baseline', 'alone')]['real_time_x']:.2f}x)" in line
    assert f"first attempt {alone['to_first_attempt_s']:.1f} s on a warm cache" in line
    agreed = speed.agreement(ROOT / "records" / "issue49" / "levers_gate_400-439.json", "default")
    assert f"MPPH {agreed['lever']['mpph']['mean']:.0f} against {agreed['full']['mpph']['mean']:.0f}" in line


def test_the_agreement_gate_reports_where_a_lever_leans():
    agreement = benchmark("agreement")
    row = lambda ladder, slips: {  # noqa: E731
        "cycle_breakdown_s": {"recovery": ladder}, "failures": {"collision": 1, "slipped": slips},
        "reflexes": 2, "empty_looks": 10,
    }  # fmt: skip
    full = [row(50.0 + k, 2) for k in range(6)]
    leaning = [row(80.0 + k, 2) for k in range(6)]
    found = agreement.leans(full, leaning)
    assert found["the ladder's s"]["full"] == 52.5 and found["the ladder's s"]["lever"] == 82.5
    assert found["the ladder's s"]["p"] < 1e-6  # 30 s apart with a spread of 2: no chance
    assert found["collisions"]["lever"] == 1.0
