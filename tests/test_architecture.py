"""The dependency direction of the code base: one way, no cycles.

The rule, lowest layer first; a module may import its own layer and the layers above it in
this list, never one below it:

    continuum                      the continuum physics and routes
    DEM                            harness (package), harness.scenarios, harness.snapshot,
                                   harness.dem* (the DEM core and its engines)
    coarse-graining                harness.coarse_grain, harness.cg*, harness.energy_budget,
                                   harness.top_layer, harness.boundary_values
    validation                     validation.*
    CLI                            harness.cli, harness.commands.* (the only layer that knows all)

i.e. continuum ← DEM ← coarse-graining ← validation ← CLI. Within the DEM layer, the run package
``harness.dem.run`` keeps an order of its own (``RUN_ORDER``) and is imported through its
``__init__`` only. Every import counts, including imports inside functions (they hide cycles
from Python but not from the design), and so do imports under ``if TYPE_CHECKING:`` (an
annotation names a dependency too: a cycle through one is a cycle of the design). The check is
made on the syntax trees of the files (``ast``), so it needs no optional dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("continuum", "harness", "validation")
#: (layer, module prefixes), lowest first; a module belongs to the layer of its longest prefix.
LAYERS = (
    ("continuum", ("continuum",)),
    ("DEM", ("harness", "harness.scenarios", "harness.snapshot", "harness.dem")),
    ("coarse-graining", ("harness.coarse_grain", "harness.cg", "harness.energy_budget", "harness.top_layer",
                         "harness.boundary_values")),
    ("validation", ("validation",)),
    ("CLI", ("harness.cli", "harness.commands")),
)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            if "__pycache__" in f.parts:
                continue
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


MODULES = _modules()


def _prefix_match(mod: str, prefix: str) -> bool:
    return mod == prefix or mod.startswith(prefix + ".")


def layer_of(mod: str) -> int | None:
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if _prefix_match(mod, p) and (best is None or len(p) > best[0]):
                best = (len(p), i)
    return None if best is None else best[1]


def _known(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(mod: str) -> set[str]:
    """In-project modules ``mod`` imports (``from X import m`` with X.m a module counts as X.m)."""
    f = MODULES[mod]
    tree = ast.parse(f.read_text(), filename=str(f))
    is_pkg = f.name == "__init__.py"
    deps: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                k = _known(a.name)
                if k:
                    deps.add(k)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = mod.split(".") if is_pkg else mod.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] not in PACKAGES:
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                k = sub if sub in MODULES else _known(base)
                if k:
                    deps.add(k)
    deps.discard(mod)
    return deps


GRAPH = {m: imports_of(m) for m in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_checker_sees_what_it_should():
    # The walker must find function-level and relative imports, or the rules below prove nothing.
    assert "validation.pipeline" in GRAPH["harness.commands.validate"] or \
        "validation.config" in GRAPH["harness.commands.validate"]
    assert "continuum.model" in GRAPH["continuum.routes"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    # An import that runs only for type checkers is a dependency too (no exemption).
    assert "TYPE_CHECKING" in MODULES["continuum.boundary"].read_text()
    assert "continuum.model" in GRAPH["continuum.boundary"]


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_every_module_has_a_layer(mod):
    assert layer_of(mod) is not None, f"{mod}: place it in a layer of LAYERS in tests/test_architecture.py"


def test_no_upward_import():
    bad = []
    for mod, deps in sorted(GRAPH.items()):
        lm = layer_of(mod)
        for d in sorted(deps):
            ld = layer_of(d)
            if lm is not None and ld is not None and ld > lm:
                bad.append(f"{mod} ({LAYERS[lm][0]}) imports {d} ({LAYERS[ld][0]})")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_no_import_cycle():
    cycles = _cycles(GRAPH)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


#: The run package (one DEM run: state, phases, provenance), its modules lowest first: each imports
#: only modules listed before it; its ``__init__`` is the front door, the only part of it that
#: code outside the package imports.
RUN_PACKAGE = "harness.dem.run"
RUN_ORDER = ("state", "spec", "result", "progress", "rundir", "stats", "window", "ordering", "start",
             "provenance", "phases")


def test_the_run_package_imports_downward_only():
    mods = sorted(m for m in MODULES if m.startswith(RUN_PACKAGE + "."))
    assert mods == sorted(f"{RUN_PACKAGE}.{m}" for m in RUN_ORDER), \
        f"place each module of {RUN_PACKAGE} in RUN_ORDER in tests/test_architecture.py"
    # the walker resolves the package's relative imports (`from .state`, `from .. import chunks`)
    assert {f"{RUN_PACKAGE}.state", "harness.dem.chunks", "harness.dem.steady"} <= GRAPH[f"{RUN_PACKAGE}.window"]
    bad = []
    for i, name in enumerate(RUN_ORDER):
        mod = f"{RUN_PACKAGE}.{name}"
        for d in sorted(GRAPH[mod]):
            if d == RUN_PACKAGE or (d.startswith(RUN_PACKAGE + ".") and d.rpartition(".")[2] not in RUN_ORDER[:i]):
                bad.append(f"{mod} imports {d}")
    assert not bad, "imports against the order of the run package:\n" + "\n".join(bad)


def test_the_run_package_is_entered_by_its_front_door():
    bad = [f"{m} imports {d}" for m, deps in sorted(GRAPH.items()) if not _prefix_match(m, RUN_PACKAGE)
           for d in sorted(deps) if d.startswith(RUN_PACKAGE + ".")]
    assert not bad, f"import {RUN_PACKAGE} itself, not its modules:\n" + "\n".join(bad)
    assert RUN_PACKAGE in GRAPH["harness.dem"] and RUN_PACKAGE in GRAPH["harness.dem.executor"]


def test_the_coarse_graining_key_leaves_out_the_dem_runner():
    # The committed DEM entries are keyed by the code of the coarse-graining (validation.dataset.
    # cg_code): an edit of the DEM runner (lifecycle, engines) must not make them "coarse-grained by an
    # earlier CG version". Importing any harness.dem module runs harness/dem/__init__, i.e. the runner.
    from validation.cache import module_closure
    from validation.dataset import CG_MODULE

    closure = module_closure((CG_MODULE,))
    assert "harness.cg.averaging" in closure and "harness.time_mean" in closure
    assert not [m for m in closure if m == "harness.dem" or m.startswith("harness.dem.")]


#: The one home of the data set's, the report's and the benchmarks' paths.
LAYOUT_MODULE = "harness.layout"
#: Top-level folders of the upper layers' files (data set, reports, benchmarks, scenario files).
UPPER_FOLDERS = ("validation", "benchmarks")


def path_couplings(mod: str) -> list[str]:
    """String constants (docstrings aside) of ``mod`` that spell a folder of an upper layer as a
    path: "validation", "benchmarks", "validation/…", "report_*": a coupling through files that the
    import graph cannot see."""
    tree = ast.parse(MODULES[mod].read_text())
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docs.add(id(first.value))
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            v = node.value
            if v in UPPER_FOLDERS or any(v.startswith(f + "/") for f in UPPER_FOLDERS) or v.startswith("report_*"):
                bad.append(f"{mod}:{node.lineno}: {v!r}")
    return bad


def test_the_path_checker_sees_what_it_should(tmp_path):
    src = 'X = Path(__file__).parents[2] / "validation" / "results"\nY = "benchmarks/results"\n"""not a doc"""\n'
    f = tmp_path / "probe.py"
    f.write_text('"""Doc naming validation/results is fine."""\n' + src)
    MODULES["probe_module"] = f
    try:
        assert len(path_couplings("probe_module")) == 2
    finally:
        del MODULES["probe_module"]


def test_no_path_coupling_climbs_the_layers():
    """Below the validation layer only `harness.layout` spells a path of the data set, the reports,
    the benchmarks or the scenario files; every other module takes its paths from there (or as
    arguments), so the lowest layer never reads the upper layers' files."""
    lowest_upper = next(i for i, (name, _) in enumerate(LAYERS) if name == "validation")
    bad = []
    for mod in sorted(MODULES):
        lm = layer_of(mod)
        if mod == LAYOUT_MODULE or lm is None or lm >= lowest_upper:
            continue
        bad += path_couplings(mod)
    assert not bad, "paths of upper layers spelled below them:\n" + "\n".join(bad)
