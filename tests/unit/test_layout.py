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
