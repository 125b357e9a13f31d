"""The cell senses, the simulator judges: ground truth is reached only through binpick.cell.referee, and what the
referee says never decides what the cell does next. A static check of the source, so that it holds for code paths
no episode happens to take."""

import ast
from pathlib import Path

import pytest

BINPICK = Path(__file__).resolve().parents[2] / "binpick"
CELL = BINPICK / "cell"
DOOR = CELL / "referee"
BUILDER = CELL / "workcell.py"  # builds the pile and keeps its roster; asks it nothing
# What only the referee may ask: its own questions, and the simulator's calls that answer them.
TRUTH = {
    "in_source", "delivered", "where_left", "where", "accounting", "object_at", "held_object", "arm_hits_tote",
    "describe", "poses", "objects", "body_position", "body_pose", "body_speed", "distance_to", "fingers_touching",
    "getBasePositionAndOrientation", "getContactPoints", "getClosestPoints", "getAABB", "target",
}  # fmt: skip
TRUTH_MODULES = ("binpick.sim.grasp_truth", "binpick.sim.contacts")


def _cell_modules():
    return [p for p in sorted(CELL.rglob("*.py")) if DOOR not in p.parents and p != BUILDER]


def _on_referee(node: ast.AST) -> bool:
    """An expression that goes through the door: `referee`, `x.referee`, `x.referee.y`."""
    while isinstance(node, (ast.Attribute, ast.Call, ast.Subscript)):
        if isinstance(node, ast.Attribute) and node.attr == "referee":
            return True
        node = node.func if isinstance(node, ast.Call) else node.value
    return isinstance(node, ast.Name) and node.id == "referee"


def _conditions(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, (ast.If, ast.While, ast.IfExp, ast.Assert)):
            yield node.test
        elif isinstance(node, ast.comprehension):
            yield from node.ifs


@pytest.mark.parametrize("path", _cell_modules(), ids=lambda p: str(p.relative_to(BINPICK)))
def test_cell_code_reaches_truth_only_through_the_referee(path):
    tree = ast.parse(path.read_text())
    wrong = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in TRUTH and not _on_referee(node.value):
            wrong.append(f"line {node.lineno}: .{node.attr}")
    assert not wrong, f"{path.name} asks the simulator's truth outside the referee: {wrong}"


@pytest.mark.parametrize("path", _cell_modules(), ids=lambda p: str(p.relative_to(BINPICK)))
def test_no_decision_in_the_cell_reads_what_the_referee_says(path):
    tree = ast.parse(path.read_text())
    told = set()  # names bound to a referee's answer
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and _on_referee(node.value):
            told |= {t.id for t in node.targets if isinstance(t, ast.Name)}
    wrong = []
    for test in _conditions(tree):
        for node in ast.walk(test):
            if _on_referee(node) or (isinstance(node, ast.Name) and node.id in told):
                wrong.append(f"line {test.lineno}")
                break
    assert not wrong, f"{path.name} decides by the referee's answer: {wrong}"


def test_only_the_door_imports_the_truth_modules():
    wrong = []
    for path in sorted(BINPICK.rglob("*.py")):
        if DOOR in path.parents or (BINPICK / "sim") in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            if any(n.startswith(TRUTH_MODULES) for n in names):
                wrong.append(f"{path.relative_to(BINPICK)}:{node.lineno}")
    assert not wrong, f"ground-truth modules imported outside binpick.cell.referee: {wrong}"


def test_the_check_catches_a_decision_by_truth(tmp_path):
    """The checks above would fail on the two ways truth leaks in: asking it directly, and branching on it."""
    asked = ast.parse("def f(cell):\n    if cell.wc.held_object() is None:\n        return 1\n")
    assert any(isinstance(n, ast.Attribute) and n.attr in TRUTH and not _on_referee(n.value) for n in ast.walk(asked))
    branched = ast.parse("def f(cell):\n    held = cell.referee.held_object()\n    if held:\n        return 1\n")
    told = {t.id for n in ast.walk(branched) if isinstance(n, ast.Assign) and _on_referee(n.value) for t in n.targets}
    assert any(isinstance(n, ast.Name) and n.id in told for c in _conditions(branched) for n in ast.walk(c))


def test_the_contract_names_every_room_outside_the_door():
    """import-linter's forbidden contract lists its sources by name: a new room must join it."""
    import tomllib

    contracts = tomllib.loads((BINPICK.parent / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    sources = next(c for c in contracts if c["type"] == "forbidden")["source_modules"]
    rooms = {f"binpick.cell.{p.stem}" for p in CELL.glob("*.py") if p.stem != "__init__"}
    rooms |= {f"binpick.cell.{p.parent.name}" for p in CELL.glob("*/__init__.py") if p.parent != DOOR}
    assert rooms <= set(sources), sorted(rooms - set(sources))
