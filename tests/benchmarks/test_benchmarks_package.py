"""benchmarks/ is a package: no module edits sys.path, and its README lists every module."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks"


def _modules():
    return [p for p in sorted(BENCH.rglob("*.py")) if p.name != "__init__.py"]


def test_no_benchmark_edits_sys_path():
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", None) == "sys":
                raise AssertionError(f"{path.relative_to(ROOT)} touches sys.path")


def test_the_readme_lists_every_benchmark():
    readme = (BENCH / "README.md").read_text()
    for path in _modules():
        name = ".".join(path.relative_to(BENCH).with_suffix("").parts)
        assert f"`{name}`" in readme, f"benchmarks/README.md does not list {name}"


def test_no_benchmark_imports_a_sibling_by_its_bare_name():
    """Run with python -m, `import speed` finds nothing: siblings are imported as benchmarks.NAME, lazy ones too."""
    names = {p.stem for p in _modules()}
    bare = []
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                bare += [f"{path.name}:{node.lineno}" for a in node.names if a.name in names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in names:
                bare.append(f"{path.name}:{node.lineno}")
    assert bare == []
