"""The one-direction import rule of ``docs/architecture.md`` ("Import order").

Every module of ``stabkit`` is parsed with :mod:`ast` (imports inside
functions and under ``TYPE_CHECKING`` count too: a deferred import is still a
dependency). Each module belongs to a layer; an import may point only to a
lower layer, or sideways along an edge listed in ``SIDEWAYS``. No cycle
between packages is allowed either.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import stabkit

ROOT = Path(stabkit.__file__).resolve().parent

# Layer of each package / top-level module; lower numbers sit lower.
LAYER = {
    "stabkit": 0, "errors": 0, "_checks": 0, "output": 0, "plotting": 0, "disk_cache": 0,
    "models": 1,
    "spec": 2,
    "analysis": 3,
    "simulation": 4,
    "validation": 5, "sweep": 5,
    "report": 6,
    "cli": 7, "testing": 7, "explore": 7,
    "__main__": 8,
}
# The base modules (layer 0) may import each other (cycles are still tested).
# Imports between two packages of the same layer that are allowed. validation
# builds the (K, B) map of the report through sweep.run_sweep; sweep never
# imports validation.
SIDEWAYS = {("validation", "sweep")}


def _module_name(path: Path) -> tuple[list[str], bool]:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts = parts[:-1]
    return parts, is_pkg


def _targets(path: Path, text: str | None = None):
    """(line, absolute dotted target) of every import in ``path`` (or in ``text`` as if it were there)."""
    parts, is_pkg = _module_name(path)
    here = parts if is_pkg else parts[:-1]
    text = path.read_text(encoding="utf-8") if text is None else text
    for node in ast.walk(ast.parse(text, str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "stabkit":  # from stabkit import models / from .. import x
                for alias in node.names:
                    yield node.lineno, f"stabkit.{alias.name}"
            else:
                yield node.lineno, target


def _unit(dotted: str) -> str | None:
    """The layer unit of a dotted stabkit name (package or top-level module)."""
    parts = dotted.split(".")
    if parts[0] != "stabkit":
        return None
    if len(parts) == 1:
        return "stabkit"
    if parts[1] == "__version__":
        return "stabkit"
    return parts[1]


def package_imports() -> list[tuple[str, str, str]]:
    """(source unit, target unit, "file:line") of every import between units."""
    edges = []
    for path in sorted(ROOT.rglob("*.py")):
        parts, _ = _module_name(path)
        src = _unit(".".join(parts))
        for line, target in _targets(path):
            dst = _unit(target)
            if dst is not None and dst != src:
                edges.append((src, dst, f"{path.relative_to(ROOT.parent)}:{line}"))
    return edges


def test_every_module_has_a_layer():
    units = {_unit(".".join(_module_name(p)[0])) for p in ROOT.rglob("*.py")}
    assert units - set(LAYER) == set(), "give the new module a layer in LAYER and in docs/architecture.md"


def upward(edges):
    bad = []
    for src, dst, where in edges:
        sideways = LAYER[dst] == LAYER[src] and LAYER[src] > 0 and (src, dst) not in SIDEWAYS
        if LAYER[dst] > LAYER[src] or sideways:
            bad.append(f"{where}: {src} imports {dst}")
    return bad


def cycles(edges) -> list[list[str]]:
    """Strongly connected components of more than one unit (Tarjan)."""
    graph: dict[str, set[str]] = {}
    for src, dst, _ in edges:
        graph.setdefault(src, set()).add(dst)
        graph.setdefault(dst, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_upward_import():
    assert upward(package_imports()) == []


def test_no_cycle_between_packages():
    assert cycles(package_imports()) == []


@pytest.mark.parametrize("edges, n_up, n_cycles", [
    ([("models", "analysis", "a:1"), ("analysis", "models", "b:1")], 1, 1),
    ([("validation", "sweep", "a:1")], 0, 0),
    ([("sweep", "validation", "a:1")], 1, 0),
    ([("validation", "report", "a:1"), ("report", "validation", "b:1")], 1, 1),
])
def test_the_checks_catch_what_they_should(edges, n_up, n_cycles):
    assert len(upward(edges)) == n_up
    assert len(cycles(edges)) == n_cycles


def test_relative_imports_resolve():
    path = ROOT / "validation" / "run.py"
    text = ("def f():\n    from ..report.render import x\n    from . import verdict\n"
            "    from .. import analysis\n    import stabkit.cli.main\n")
    assert [t for _, t in _targets(path, text)] == [
        "stabkit.report.render", "stabkit.validation", "stabkit.analysis", "stabkit.cli.main"]
    init = ROOT / "analysis" / "__init__.py"
    assert [t for _, t in _targets(init, "from .transfer import as_tf\n")] == ["stabkit.analysis.transfer"]


# ----------------------------------------------------------------------------- citations
# Files another change is rewriting; their citations go with that rewrite.
# Remove an entry once the file is clean (the test then holds it clean).
PENDING: set[str] = set()  # modules still to be reworded (none left)
REPO = ROOT.parent


def _cited_texts():
    for path in sorted(ROOT.rglob("*.py")) + [REPO / "analyses" / "rossa2013.toml",
                                               ROOT / "data" / "rossa2013.toml"] + sorted((REPO / "benchmarks").glob("*.py")):
        pending = path.is_relative_to(ROOT) and path.relative_to(ROOT).as_posix() in PENDING
        if path.exists() and not pending:
            yield path, path.read_text(encoding="utf-8")


def test_no_module_cites_a_document_or_an_issue_the_reader_cannot_open():
    bad = []
    for path, text in _cited_texts():
        for n, line in enumerate(text.splitlines(), 1):
            if re.search(r"DESIGN\.md|\bissue[- ]?#?\d+|\bissue's\b", line, re.I):
                bad.append(f"{path.relative_to(REPO)}:{n}: {line.strip()}")
    assert bad == []


def test_cited_repository_documents_exist():
    for path, text in _cited_texts():
        for doc in re.findall(r"\bdocs/[\w.-]+\.md", text):
            assert (REPO / doc).exists(), f"{path.relative_to(REPO)} cites {doc}"


def test_no_benchmark_history_in_comments():
    # dates and "measured ... faster" belong in the README's benchmark table or the commit message
    bad = []
    for path, text in _cited_texts():
        for n, line in enumerate(text.splitlines(), 1):
            if re.search(r"\b20[1-3]\d-[01]\d-[0-3]\d\b|\bmeasured 20|\d+(\.\d+)? ?[x×] (faster|slower)", line):
                bad.append(f"{path.relative_to(REPO)}:{n}: {line.strip()}")
    assert bad == []


# ----------------------------------------------------------------------------- fields, not flags
def _raised_texts(path: Path):
    """(line, text) of every string constant inside a ``raise`` or an error constructor call."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        calls = []
        if isinstance(node, ast.Raise) and node.exc is not None:
            calls.append(node.exc)
        elif isinstance(node, ast.Call) and getattr(node.func, "id", "").endswith("Error"):
            calls.append(node)
        for c in calls:
            for sub in ast.walk(c):
                if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
                    yield sub.lineno, sub.value


def test_the_library_names_parameters_not_cli_flags():
    # The CLI maps fields to its flags (cli/common.py, locate); below it, messages and
    # InputError fields use the parameter names a Python caller knows.
    bad = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("cli/"):
            continue
        for line, text in _raised_texts(path):
            if re.search(r"(^|[\s(])--[a-z]", text):
                bad.append(f"{rel}:{line}: {text.strip()[:80]}")
    assert bad == []
