"""Layers import downward only: no import cycle among the spacerobot modules, read from the source with ``ast``.

Every ``import`` counts, at module level and inside functions (a lazy import is still a dependency), except those
under ``if TYPE_CHECKING:``, which never run (annotations only). ``from pkg import name`` depends on the
submodule ``pkg.name`` if there is one, else on ``pkg``. Importing ``a.b`` is not counted as depending on the
package ``a`` itself (Python runs ``a/__init__`` first, but that is the package's entrance, not a layer).
"""

from __future__ import annotations

import ast
import graphlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "spacerobot"


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


class _Imports(ast.NodeVisitor):
    def __init__(self) -> None:
        self.found: list[tuple[int, str | None, list[str]]] = []  # (level, module, names)

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking(node.test):
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for a in node.names:
            self.found.append((0, a.name, []))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        self.found.append((node.level, node.module, [a.name for a in node.names]))


def import_graph(package_dir: Path) -> dict[str, set[str]]:
    """module -> the package's modules it imports (see the module docstring for what counts)."""
    root = package_dir.name
    modules: dict[str, tuple[Path, bool]] = {}
    for p in sorted(package_dir.rglob("*.py")):
        parts = list(p.relative_to(package_dir.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        modules[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    graph: dict[str, set[str]] = {}
    for name, (path, is_pkg) in modules.items():
        here = name if is_pkg else name.rpartition(".")[0]
        visitor = _Imports()
        visitor.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        deps: set[str] = set()
        for level, module, names in visitor.found:
            if level:
                base = here.split(".")[: len(here.split(".")) - (level - 1)]
                target = ".".join(base + ([module] if module else []))
            else:
                target = module or ""
            if not (target == root or target.startswith(root + ".")):
                continue
            if not names:
                if target in modules:
                    deps.add(target)
                continue
            for n in names:
                if f"{target}.{n}" in modules:
                    deps.add(f"{target}.{n}")
                elif target in modules:
                    deps.add(target)
        deps.discard(name)
        graph[name] = deps
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (a list of modules, first == last), or None."""
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as exc:
        return list(exc.args[1])
    return None


def test_no_import_cycle_among_spacerobot_modules():
    graph = import_graph(SRC)
    assert len(graph) > 30 and "spacerobot.paper" in graph  # the walk found the package
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_layers_of_the_reproduction_point_downward():
    g = import_graph(SRC)
    # the catalogue is below the report and the pipeline; the HTML reads only the catalogue, never the pipeline
    assert "spacerobot.paper" in g["spacerobot.experiments"]
    assert "spacerobot.paper" in g["spacerobot.report.html"]
    assert "spacerobot.paper" in g["spacerobot.report.figures"]
    for mod in ("spacerobot.paper", "spacerobot.report.html", "spacerobot.report.figures",
                "spacerobot.report.robustness", "spacerobot.report.claims", "spacerobot.plotting", "spacerobot.result"):
        assert "spacerobot.experiments" not in g[mod], mod
        assert "spacerobot.cli" not in g[mod], mod
    # the generic plotting stack knows nothing of the paper or the report
    assert not {d for d in g["spacerobot.plotting"] if d.startswith(("spacerobot.paper", "spacerobot.report"))}
    # the folder helpers live in _files, which imports nothing above it
    assert g["spacerobot._files"] <= {"spacerobot.errors"}


def test_html_takes_scenario_names_from_the_catalogue():
    text = (SRC / "report" / "html.py").read_text(encoding="utf-8")
    for name in ("nnft_paper_case1", "nnft_strong_case1", 'rep.scenarios["mbft"]', 'sc["pd"]', "from ..experiments"):
        assert name not in text, name


# -- negative controls: the same functions on synthetic packages ------------------------------------------------
def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    pkg = tmp_path / "pkg"
    for rel, text in files.items():
        p = pkg / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    return pkg


def test_a_cycle_through_a_lazy_import_is_found(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "from . import b\n",
        "sub/__init__.py": "",
        "sub/c.py": "def f():\n    from ..a import x\n",  # lazy import inside a function
        "b.py": "import pkg.sub.c\n",
    })
    g = import_graph(pkg)
    assert g["pkg.a"] == {"pkg.b"} and g["pkg.b"] == {"pkg.sub.c"} and g["pkg.sub.c"] == {"pkg.a"}
    cycle = find_cycle(g)
    assert cycle is not None and set(cycle) == {"pkg.a", "pkg.b", "pkg.sub.c"}


def test_type_checking_imports_do_not_count_and_an_acyclic_package_passes(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "from .a import A\n",
        "a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import B\nclass A: ...\n",
        "b.py": "from .a import A\nimport numpy\n",
    })
    g = import_graph(pkg)
    assert g == {"pkg": {"pkg.a"}, "pkg.a": set(), "pkg.b": {"pkg.a"}}
    assert find_cycle(g) is None


@pytest.mark.parametrize("graph", [{"x": {"y"}, "y": {"x"}}, {"x": {"y"}, "y": {"z"}, "z": {"x"}, "w": set()}])
def test_find_cycle_on_synthetic_graphs(graph):
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1]
    assert find_cycle({"x": {"y"}, "y": set()}) is None
