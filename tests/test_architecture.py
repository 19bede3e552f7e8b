"""The package's architecture, checked from its source: public JAX only, no re-interpretation
of jaxprs, no import circles, the command line at the top of the import graph."""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "jaxctrl"

# what jaxctrl must not use (issue "one honest core"): private JAX, the escape hatches JAX
# marks as unsafe, trace-state reads, and evaluating jaxprs by binding primitives
FORBIDDEN = {
    r"jax\._src": "private JAX",
    r"DO_NOT_USE": "an unsafe JAX internal",
    r"trace_state|find_top_trace|core\.get_aval|unsafe_am_i": "reading JAX's trace state",
    r"\.bind\(|eval_jaxpr|jaxprs_in_params|make_jaxpr|\.eqns\b|extend\.core": "re-evaluating jaxprs",
    r"LinearizeTracer|JVPTracer|BatchTracer|JaxprTracer": "sniffing tracer types",
    r"jax\.extend": "jax.extend (allowed only where JAX documents it, tested on every version)",
}


def _sources():
    return sorted(PACKAGE.rglob("*.py"))


def _code_without_docstrings(path):
    """The source with docstrings and comments blanked (they may name what the code avoids)."""
    text = path.read_text()
    tree = ast.parse(text)
    lines = text.splitlines()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(getattr(body[0], "value", None), ast.Constant) \
                and isinstance(body[0].value.value, str):
            for i in range(body[0].lineno - 1, body[0].end_lineno):
                lines[i] = ""
    return "\n".join(re.sub(r"#.*$", "", line) for line in lines)


def test_the_package_uses_public_jax_only_and_never_re_evaluates_a_jaxpr():
    found = []
    for path in _sources():
        code = _code_without_docstrings(path)
        for pattern, what in FORBIDDEN.items():
            for m in re.finditer(pattern, code):
                line = code[:m.start()].count("\n") + 1
                found.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {what} ({m.group(0)})")
    assert not found, "\n".join(found)


def test_the_scan_finds_what_it_forbids(tmp_path):
    # the check itself can fail: a file with each forbidden use is caught
    bad = tmp_path / "bad.py"
    bad.write_text('"""docstring: jax._src is only named here"""\n'
                   "from jax._src import core\n"
                   "x = core.trace_state_clean()\n"
                   "y = prim.bind(1, 2)\n")
    code = _code_without_docstrings(bad)
    hits = [what for pattern, what in FORBIDDEN.items() if re.search(pattern, code)]
    assert "private JAX" in hits and "re-evaluating jaxprs" in hits
    assert "reading JAX's trace state" in hits
    assert _code_without_docstrings(bad).count("jax._src") == 1  # not the docstring's


def _module_name(path):
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules():
    return {_module_name(p): p for p in _sources()}


def _resolve(name, modules):
    """The module `name` stands for: itself, or its nearest enclosing package module."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph():
    """{module: set of jaxctrl modules it imports} (every import, at any depth in the file)."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        package = name if is_package else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - node.level + 1]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                # `from pkg import sub` imports the submodule where there is one
                targets = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in modules else stem
                           for a in node.names]
            for target in targets:
                if target.split(".")[0] != "jaxctrl":
                    continue
                resolved = _resolve(target, modules)
                if resolved and resolved != name:
                    edges.add(resolved)
        graph[name] = edges
    return graph


def _cycles(graph):
    """Every strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_import_graph_has_no_circles():
    graph = import_graph()
    assert "jaxctrl.simulate" in graph and graph["jaxctrl.tune.run"]
    # a package's __init__ importing its own submodules is how a package is made, not a
    # circle; every other edge back up the graph is
    def strip(name, edges):
        return {e for e in edges if not (name.startswith(e + ".") and e != "jaxctrl")}
    graph = {k: strip(k, v) for k, v in graph.items()}
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_library_module_imports_the_command_line():
    graph = import_graph()
    for module, edges in graph.items():
        if module.startswith("jaxctrl.cli") or module == "jaxctrl.__main__":
            continue
        assert not {e for e in edges if e.startswith("jaxctrl.cli")}, module


@pytest.mark.parametrize("unused", ["chex", "lineax"])
def test_declared_dependencies_are_imported(unused):
    pyproject = (PACKAGE.parent / "pyproject.toml").read_text()
    dependencies = pyproject.split("dependencies = [", 1)[1].split("]", 1)[0]
    declared = unused in dependencies
    imported = any(re.search(rf"^\s*(import|from) {unused}\b", p.read_text(), re.M)
                   for p in _sources())
    assert declared == imported, f"{unused}: declared {declared}, imported {imported}"


def test_the_lower_bounds_are_the_versions_the_floor_run_pins():
    root = PACKAGE.parent
    pyproject = (root / "pyproject.toml").read_text()
    dependencies = pyproject.split("dependencies = [", 1)[1].split("]", 1)[0]
    bounds = dict(re.findall(r'"([A-Za-z0-9_\-]+)>=([0-9.]+)"', dependencies))
    pins = dict(re.findall(r"^([A-Za-z0-9_\-]+)==([0-9.]+)$", (root / ".ci" / "floor.txt").read_text(), re.M))
    assert bounds and bounds == pins
