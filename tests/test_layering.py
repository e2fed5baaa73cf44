"""The package's layers import only the layers above them (docs/design.md), and its
modules form no import cycle.

Order: the base modules (errors, units, compile_cache, output_folders, calibrate) serve
all; then
elements, network, steady, transient, frequency, optimise, report, cli. Every import is
read from the source (module level and inside functions), so a deferred import cannot
hide an upward edge. An import inside a function says why it is there, in a
``# deferred: <reason>`` comment (a cycle it breaks, a heavy optional import it defers,
the CLI's start-up it keeps short).
"""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[1] / "hydronet"
BASE = {"errors", "units", "compile_cache", "output_folders", "calibrate", "__init__"}
LAYERS = ["elements", "network", "steady", "transient", "frequency", "optimise", "report",
          "cli"]
# Upward edges still to be removed (tracked in the element-protocol issue): the study
# driver draws its figures itself instead of handing its tables to the caller.
KNOWN_UPWARD: set[tuple[str, str]] = set()
# The frequency view uses the element laws and the network, not the transient's internals:
# no edge from frequency/ to transient/ at all (the linearisation point is built by
# network.operating_point and network.two_ports, the automatic dt is network.time_step's).
KNOWN_FREQUENCY_ON_TRANSIENT: set[tuple[str, str]] = set()


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> int | None:
    """Index of a hydronet module's layer; None for the base modules and the package."""
    parts = module.split(".")
    if len(parts) == 1 or parts[1] in BASE:
        return None
    return LAYERS.index(parts[1])


def _imports() -> nx.DiGraph:
    graph = nx.DiGraph()
    modules = {_module_name(p) for p in PACKAGE.rglob("*.py")}
    for path in PACKAGE.rglob("*.py"):
        source = _module_name(path)
        graph.add_node(source)
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for name in names:
                if name in modules and name != source and name.startswith("hydronet."):
                    graph.add_edge(source, name, top=node.col_offset == 0)
    return graph


def test_no_module_imports_a_layer_below_it():
    upward = set()
    for source, target in _imports().edges:
        src, dst = _layer(source), _layer(target)
        if src is not None and dst is not None and dst > src:
            upward.add((source, target))
    assert upward <= KNOWN_UPWARD, sorted(upward - KNOWN_UPWARD)
    # the known exceptions still exist (remove them here once they are gone)
    assert upward >= KNOWN_UPWARD, sorted(KNOWN_UPWARD - upward)


def test_the_frequency_view_does_not_import_the_transient():
    edges = {(s, d) for s, d in _imports().edges
             if s.startswith("hydronet.frequency") and d.startswith("hydronet.transient")}
    assert edges == KNOWN_FREQUENCY_ON_TRANSIENT, sorted(edges ^ KNOWN_FREQUENCY_ON_TRANSIENT)


def test_no_import_cycle_between_modules():
    """No cycle among module-level imports, nor any through a deferred import, except a
    package's own ``__init__`` re-exporting its modules."""
    graph = _imports()
    edges = [(s, t) for s, t in graph.edges
             if not (t.startswith(s + ".") or s.startswith(t + "."))]
    cycles = list(nx.simple_cycles(nx.DiGraph(edges)))
    assert not cycles, cycles[:3]


def _undeclared_deferred_imports(source: str) -> list[int]:
    """Lines of the imports inside functions of ``source`` that carry no ``# deferred:``
    comment: on the import's own lines, on the line directly above it, or on the line
    directly above the first of its run of consecutive import statements (one comment
    covers a group)."""
    comments = {tok.start[0] for tok in tokenize.generate_tokens(io.StringIO(source).readline)
                if tok.type == tokenize.COMMENT and tok.string.startswith("# deferred:")}
    lines = source.splitlines()

    def comment_above(stmt: ast.stmt) -> bool:
        above = stmt.lineno - 1
        return above in comments and lines[above - 1].lstrip().startswith("#")

    bare = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for block in ast.walk(fn):
            for field in ("body", "orelse", "finalbody", "handlers"):
                stmts = getattr(block, field, None)
                if not isinstance(stmts, list):
                    continue
                first = None  # the first import of the current run
                for stmt in stmts:
                    if not isinstance(stmt, ast.Import | ast.ImportFrom):
                        first = None
                        continue
                    first = first or stmt
                    own = any(n in comments for n in range(stmt.lineno, stmt.end_lineno + 1))
                    if not (own or comment_above(stmt) or comment_above(first)):
                        bare.append(stmt.lineno)
    return sorted(set(bare))


def test_every_import_inside_a_function_says_why():
    """An import inside a function breaks a real cycle or defers a heavy optional import
    or the CLI's start-up, and says which in a ``# deferred:`` comment; any other import
    belongs at the top of its module."""
    bare = [f"{path.relative_to(PACKAGE.parent)}:{line}"
            for path in sorted(PACKAGE.rglob("*.py"))
            for line in _undeclared_deferred_imports(path.read_text())]
    assert not bare, bare


def test_the_deferred_import_check_finds_a_bare_import():
    """The check above can fail: a bare import inside a function (alone, after a
    commented group ended by other code, or after an import whose comment is on its own
    line only) is found; a group under one comment is not."""
    source = (
        "def f():\n"
        "    # deferred: heavy optional import (scipy.stats)\n"
        "    import scipy.stats\n"
        "\n"
        "    import scipy.optimize\n"
        "    x = 1\n"
        "    import json\n"
        "    if x:\n"
        "        import re  # deferred: a cycle\n"
        "        import copy\n"
        "    return x\n"
        "\n"
        "\n"
        "def g():\n"
        "    import os\n"
    )
    assert _undeclared_deferred_imports(source) == [7, 10, 15]
