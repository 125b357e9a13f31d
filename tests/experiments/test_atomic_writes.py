"""Every file a script writes goes through one atomic helper: a write that fails halfway (a full disk, a quota, a
file-size limit) leaves the old file whole (issue 46)."""

import subprocess
import sys
import textwrap

LIMITED = textwrap.dedent("""
    import resource, sys
    from pathlib import Path
    from binpick.experiments.outdir import write_text
    resource.setrlimit(resource.RLIMIT_FSIZE, (8192, 8192))  # as `ulimit -f 8`; Python ignores SIGXFSZ
    try:
        write_text(Path(sys.argv[1]), "y" * 20000)
    except OSError as exc:
        print(exc.errno)
""")


def test_a_write_past_the_file_size_limit_leaves_the_old_file_whole(tmp_path):
    doc = tmp_path / "fidelity.md"
    doc.write_text("x" * 6000)
    result = subprocess.run([sys.executable, "-c", LIMITED, str(doc)], capture_output=True, text=True, timeout=60)
    assert result.stdout.strip() == "27", result.stderr  # EFBIG: File too large
    assert doc.read_text() == "x" * 6000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fidelity.md"]  # no temporary file left behind


def test_the_scripts_that_write_docs_use_the_atomic_helper():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for path in ("benchmarks/results.py", "benchmarks/fidelity.py", "benchmarks/round.py",
                 "binpick/experiments/report.py"):  # fmt: skip
        text = (root / path).read_text()
        assert ".write_text(" not in text.replace("outdir.write_text(", "").replace("od.write_text(", ""), path
