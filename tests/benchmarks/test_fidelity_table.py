"""benchmarks/fidelity.py table reads every step file before it writes, and a damaged one is one line (issue 46)."""

import json
import shutil

import pytest
from _helpers import ROOT, benchmark


@pytest.mark.parametrize(
    "damage, said",
    [
        (lambda text: text[:300], "is not JSON"),
        (lambda text: json.dumps({"step": "x"}), "is not a step file"),
        (
            lambda text: json.dumps({**json.loads(text), "rows": [{**json.loads(text)["rows"][0], "attempts": None}]}),
            "row 0 is not an episode row (an ok row without attempts)",
        ),
        (
            lambda text: json.dumps({**json.loads(text), "rows": [{**json.loads(text)["rows"][0], "mpph": -500}]}),
            "not a possible figure",
        ),
    ],
)
def test_a_damaged_step_file_is_one_line_and_the_doc_stays_whole(tmp_path, monkeypatch, capsys, damage, said):
    fid = benchmark("fidelity")
    steps = tmp_path / "fidelity"
    shutil.copytree(ROOT / "records" / "fidelity", steps)
    doc = tmp_path / "fidelity.md"
    shutil.copy(ROOT / "docs" / "fidelity.md", doc)
    monkeypatch.setattr(fid, "STEPS", steps)
    monkeypatch.setattr(fid, "DOC", doc)
    monkeypatch.setattr(fid, "ROOT", tmp_path)
    first = sorted(steps.glob("*.json"))[0]
    first.write_text(damage(first.read_text()))
    before = doc.read_bytes()
    monkeypatch.setattr("sys.argv", ["fidelity.py", "table"])
    assert fid.script_main("fidelity.py", fid.main) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and first.name in err and said in err and "rerun its step" in err, err
    assert doc.read_bytes() == before
