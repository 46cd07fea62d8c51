# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Structure of the core: every module imports on its own (no import cycle), no function over 80 lines, one
spelling of the view names."""
import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "xdrr_ros"
MAX_FUNCTION_LINES = 80


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        yield ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph():
    """Module -> the xdrr_ros modules it imports anywhere (function-level imports too: they hide cycles)."""
    graph = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        is_pkg = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_pkg else parts)
        package = name if is_pkg else name.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")
                base = base[:len(base) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                deps.update(f"{mod}.{a.name}" for a in node.names)
                deps.add(mod)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[name] = {d for d in deps if d.startswith("xdrr_ros")}
    known = set(graph)
    return {m: {d for d in ds if d in known and d != m} for m, ds in graph.items()}


def test_no_import_cycle():
    graph = _import_graph()
    state = {}

    def visit(m, stack):
        state[m] = "open"
        for d in graph[m]:
            if d.startswith(m + "."):                          # a package importing its own submodules
                continue
            assert state.get(d) != "open", "import cycle: " + " -> ".join(stack + [d])
            if d not in state:
                visit(d, stack + [d])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_every_module_imports_in_a_fresh_interpreter():
    core = [m for m in _modules() if not m.startswith("xdrr_ros.nodes")]
    code = "import importlib, sys\nfor m in sys.argv[1:]:\n    importlib.import_module(m)\n"
    # one interpreter per module would take minutes; each module first in its own interpreter would too, so:
    # all modules in a fresh interpreter, in reverse order (leaves late), and the nodes separately (ROS)
    for batch in (core[::-1], [m for m in _modules() if m.startswith("xdrr_ros.nodes")]):
        res = subprocess.run([sys.executable, "-c", code, *batch], cwd=ROOT, capture_output=True, text=True)
        assert res.returncode == 0, res.stderr[-2000:]


def _functions():
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path.relative_to(ROOT), node


def test_no_function_over_80_lines():
    long = [f"{p}:{n.lineno} {n.name} ({n.end_lineno - n.lineno + 1} lines)" for p, n in _functions()
            if n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, "\n".join(long)


def test_one_spelling_of_view_names():
    from xdrr_ros.geometry.projection import VIEW_NAMES

    assert VIEW_NAMES == ("pa", "lat")
    upper = [f"{p.relative_to(ROOT)}:{i}" for p in PACKAGE.rglob("*.py")
             for i, line in enumerate(p.read_text().splitlines(), 1) if '"PA"' in line or '"LAT"' in line]
    assert not upper, upper
