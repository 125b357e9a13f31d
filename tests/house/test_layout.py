"""The house rules that a reader relies on: no import circles, no private names borrowed across modules, no
function over 60 lines, and at most three modules beside the packages. The layers themselves are the
import-linter contract in pyproject.toml, which the test command runs."""

import ast
from pathlib import Path

BINPICK = Path(__file__).resolve().parents[2] / "binpick"
MAX_LINES = 60


def _modules() -> dict[str, Path]:
    out = {}
    for path in BINPICK.rglob("*.py"):
        parts = list(path.relative_to(BINPICK.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules: dict) -> list[tuple[str, str]]:
    """(module imported, name taken from it) for every import in the file, lazy and TYPE_CHECKING ones too."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, "") for a in node.names if a.name.startswith("binpick")]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + [base]).strip(".")
            if base.startswith("binpick"):
                for a in node.names:
                    full = f"{base}.{a.name}"
                    found.append((full, "") if full in modules else (base, a.name))
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {m: set() for m in modules}
    for name, path in modules.items():
        for target, _ in _imports(name, path, modules):
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name:
                graph[name].add(target)
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_circles():
    assert _circles(_graph()) == []


def test_the_circle_finder_finds_one():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_private_name_is_imported_from_another_module():
    modules = _modules()
    borrowed = [
        f"{name} takes {attr} from {target}"
        for name, path in modules.items()
        for target, attr in _imports(name, path, modules)
        if attr.startswith("_") and not attr.startswith("__") and target != name
    ]
    assert borrowed == []


def test_no_function_is_over_60_lines():
    long = []
    for path in BINPICK.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_LINES:
                    long.append(f"{path.relative_to(BINPICK)}:{node.lineno} {node.name} ({lines} lines)")
    assert long == []


def test_at_most_three_modules_beside_the_packages():
    beside = sorted(p.name for p in BINPICK.glob("*.py"))
    assert len(beside) <= 3, beside


def _module_aliases(tree, modules: dict) -> dict[str, str]:
    """Names a file binds to binpick modules: `import binpick.x as y`, `from binpick import x`."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in modules and a.asname:
                    out[a.asname] = a.name
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("binpick"):
            for a in node.names:
                if f"{node.module}.{a.name}" in modules:
                    out[a.asname or a.name] = f"{node.module}.{a.name}"
    return out


def test_no_private_name_is_read_from_another_module():
    """`module._name` is the same borrowing as `from module import _name`, and as hard to see in a diff."""
    modules = _modules()
    found = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        aliases = _module_aliases(tree, modules)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
                if node.attr.startswith("_") and not node.attr.startswith("__"):
                    found.append(f"{name}:{node.lineno} reads {aliases[node.value.id]}.{node.attr}")
    assert found == []


def _fields(cls: ast.ClassDef) -> set[str]:
    return {n.target.id for n in cls.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}


def test_no_two_classes_share_twenty_fields():
    """A record written twice drifts: the pick record is PickEvent's fields, read by the schema."""
    classes = []
    for path in BINPICK.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and len(_fields(node)) >= 20:
                classes.append((f"{path.relative_to(BINPICK)}:{node.name}", _fields(node)))
    shared = [(a, b, len(fa & fb)) for i, (a, fa) in enumerate(classes) for b, fb in classes[i + 1 :]]
    assert [s for s in shared if s[2] >= 20] == []


def test_each_interval_is_defined_once():
    """One Wilson interval and one t interval, in core/stats.py; benchmarks/ import them."""
    defined = {}
    for path in [*BINPICK.rglob("*.py"), *(BINPICK.parent / "benchmarks").rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name in ("wilson", "mean_ci"):
                defined.setdefault(node.name, []).append(str(path.relative_to(BINPICK.parent)))
    assert defined == {"wilson": ["binpick/core/stats.py"], "mean_ci": ["binpick/core/stats.py"]}


CELL_API = {"run", "result", "close", "look", "execute", "progress", "workcell", "referee"}


def _cell_attributes() -> dict[str, set[str]]:
    """Per module outside binpick/cell/, the attributes it reads of a cell: of a name `cell`, or `x.cell`."""
    out = {}
    for path in BINPICK.rglob("*.py"):
        if "cell" in path.relative_to(BINPICK).parts[:1]:
            continue
        used = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Attribute):
                continue
            v = node.value
            if (isinstance(v, ast.Name) and v.id == "cell") or (isinstance(v, ast.Attribute) and v.attr == "cell"):
                used.add(node.attr)
        if used:
            out[str(path.relative_to(BINPICK))] = used
    return out


def test_code_outside_the_cell_uses_its_small_api():
    """The cell is an API (Cell.run, result, execute, ...), not a bag of parts: eight names at most."""
    used = _cell_attributes()
    everything = set().union(*used.values())
    assert everything <= CELL_API, {m: sorted(a - CELL_API) for m, a in used.items() if a - CELL_API}
    assert len(CELL_API) <= 8


ROOMS = ["cycle.py", "reperceive.py", "slip.py", "legs.py", "cycle_bounds.py", "picks_per_view.py", "recovery"]
ROOT_SECTIONS = {"robot", "motion", "perception", "compute", "recovery", "hold", "camera", "episode", "checks"}


def test_the_cycles_rooms_take_their_ports_and_sections_not_the_cell():
    """The rooms inside cell/ get the ports record and their own config sections: no parameter is a whole cell
    and nothing reaches a section through the root config (`x.cfg.motion`)."""
    found = []
    for room in ROOMS:
        path = BINPICK / "cell" / room
        for f in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.arg) and node.arg == "cell":
                    found.append(f"{f.name}:{node.lineno} takes a cell")
                chain = isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                if chain and node.value.attr == "cfg" and node.attr in ROOT_SECTIONS:
                    found.append(f"{f.name}:{node.lineno} reads cfg.{node.attr}")
    assert found == []


def test_config_py_only_composes_and_loads():
    """Every section sits beside the code it configures; config.py defines the root Config and nothing else."""
    tree = ast.parse((BINPICK / "config.py").read_text())
    classes = [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
    assert classes == ["Config"]


def test_the_layers_page_is_current():
    """docs/layers.md is generated (python -m benchmarks.layers) from the contract and the docstrings."""
    from benchmarks import layers

    assert layers.PAGE.read_text() == layers.render(), "run: python -m benchmarks.layers"


def test_docs_hold_guides_not_evidence():
    """Weights, scene files and logs are evidence: they live under records/ (or ship in the package), not docs/."""
    docs = BINPICK.parent / "docs"
    assert [str(p.relative_to(docs)) for p in docs.rglob("*") if p.suffix in (".pt", ".npz", ".jsonl")] == []
