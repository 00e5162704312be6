"""The house rules of the source tree, read from the sources (``ast``; only ``planner`` itself is imported).

* One way: a planner module imports only modules earlier in :data:`ORDER`
  (at module level or inside functions), so there is no cycle; the README's
  Layout picture is this list.
* One adapter per outside library (:data:`ADAPTERS`): ompl only in
  ``planner/planning.py``, fcl only in ``planner/collision.py``; rerun and
  matplotlib in any module of ``viz/`` and nowhere in ``planner/``.
* ``viz`` depends on planner, never the reverse, except the command-line
  modules (``cli``, ``cli_swept``, ``matrix_cli``), which load it lazily
  (inside a function) for ``--rrd`` / ``--png``; ``viz`` never plans or checks
  collisions.
* The lazy exports of ``planner/__init__.py`` resolve and are all visible to
  type checkers.
* Docstrings and comments cite what a user has (the paper, the README, the
  package's modules), not the developers' reference notes.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# the one-way order of the library: each module may import only modules before it
ORDER = (
    "errors", "progress", "choices", "validate", "files", "journal", "budget", "geometry", "outputs",
    "dxf", "geojson", "lineio",
    "path", "vehicle", "maps", "stations", "steadyturn",
    "kinematics", "segments", "interunit", "footprint",
    "collision", "offtracking", "steering", "tractorproblem", "trajectory", "planning", "rollout", "chainsearch",
    "verification", "repair", "pathio", "navpath", "openground", "posecheck", "turntest", "template", "follow",
    "pipeline", "matrixtasks", "cluster", "matrices",
    "scenarios", "bench", "cliargs", "cli_swept", "matrix_cli", "cli",
)

# where each outside library may be imported ("viz/": any module of viz)
ADAPTERS = {
    "ompl": {"planner/planning.py"},
    "fcl": {"planner/collision.py"},
    "rerun": {"viz/"},
    "matplotlib": {"viz/"},
}

# modules allowed to reach viz/ or benchmarks/ lazily (inside a function)
LAZY_UPWARD = {"cli": {"viz"}, "cli_swept": {"viz"}, "matrix_cli": {"viz"}}  # command-line modules draw, lazily


def _sources(folder: str) -> list[Path]:
    """Every source file of a package, its subpackages included."""
    return sorted((ROOT / folder).rglob("*.py"))


def _module(path: Path) -> str:
    """The library module a file belongs to: ``planner/bench/suite.py`` is part of ``bench``."""
    parts = path.relative_to(ROOT / "planner").with_suffix("").parts
    return parts[0]


def _type_checking_block(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _imports(path: Path) -> list[tuple[str, bool]]:
    """``(absolute module name, at module level)`` for every import of a file.

    Imports under ``if TYPE_CHECKING:`` never run and are skipped.
    """
    tree = ast.parse(path.read_text(), filename=str(path))
    package_parts = list(path.relative_to(ROOT).parent.parts)
    skipped = {id(n) for block in ast.walk(tree) if _type_checking_block(block) for n in ast.walk(block)}
    top_level = {id(n) for n in tree.body}
    for block in tree.body:
        if isinstance(block, (ast.If, ast.Try)) and not _type_checking_block(block):
            top_level.update(id(n) for n in ast.walk(block))
    out = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            out.extend((alias.name, id(node) in top_level) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package_parts[:len(package_parts) - node.level + 1])
                if node.module:
                    out.append((f"{base}.{node.module}", id(node) in top_level))
                else:  # from . import x
                    out.extend((f"{base}.{alias.name}", id(node) in top_level) for alias in node.names)
            elif node.module:
                out.append((node.module, id(node) in top_level))
    return out


def _planner_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in _sources("planner"):
        module = _module(path)
        if module == "__init__":
            continue
        deps = graph.setdefault(module, set())
        for name, _ in _imports(path):
            parts = name.split(".")
            if parts[0] == "planner" and len(parts) > 1 and parts[1] != module:
                deps.add(parts[1])
    return graph


def test_the_order_names_every_library_module_once():
    assert len(set(ORDER)) == len(ORDER)
    # a new module belongs somewhere in the picture (modules of other branches may be
    # placed later: they are still held to having no cycle below)
    missing = [m for m in ORDER if not ((ROOT / "planner" / f"{m}.py").is_file()
                                        or (ROOT / "planner" / m / "__init__.py").is_file())]
    assert not missing, f"ORDER names modules that do not exist: {missing}"


def test_planner_imports_point_one_way():
    graph = _planner_graph()
    rank = {m: k for k, m in enumerate(ORDER)}
    wrong = [f"{m} imports {d}" for m, deps in graph.items() if m in rank
             for d in deps if d in rank and rank[d] >= rank[m]]
    assert not wrong, "imports against the one-way order: " + "; ".join(sorted(wrong))


def test_planner_has_no_import_cycle():
    graph = _planner_graph()
    state: dict[str, int] = {}

    def visit(node, trail):
        state[node] = 1
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                pytest.fail("import cycle: " + " -> ".join(trail + [node, dep]))
            if dep not in state:
                visit(dep, trail + [node])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [])


@pytest.mark.parametrize("library", sorted(ADAPTERS))
def test_each_outside_library_has_one_adapter(library):
    users = set()
    for folder in ("planner", "viz"):
        for path in _sources(folder):
            if any(name.split(".")[0] == library for name, _ in _imports(path)):
                users.add(path.relative_to(ROOT).as_posix())
    allowed = ADAPTERS[library]
    wrong = {u for u in users if u not in allowed and not any(a.endswith("/") and u.startswith(a) for a in allowed)}
    assert users and not wrong, f"{library} imported outside its adapter: {sorted(wrong)}"


def test_planner_reaches_viz_and_benchmarks_only_lazily_from_the_cli():
    wrong = []
    for path in _sources("planner"):
        for name, top in _imports(path):
            head = name.split(".")[0]
            if head in ("viz", "benchmarks") and (top or head not in LAZY_UPWARD.get(_module(path), ())):
                wrong.append(f"{_module(path)} imports {name}{' at import time' if top else ''}")
    assert not wrong, wrong


def test_viz_draws_and_the_library_computes():
    # pictures and recordings share their style, not each other's code
    deps = {name for name, _ in _imports(ROOT / "viz" / "plots.py")}
    assert "viz.recording" not in deps
    assert not any(name.startswith("planner.") and name.split(".")[1] in ("planning", "collision")
                   for p in _sources("viz") for name, _ in _imports(p)), "viz must not plan or check collisions"


# words that point at the developers' notes (shared/reference, shared/seed, "the deck") rather than at the paper
# (a robot's deck, the platform a load sits on, is another word)
_PRIVATE_CITATIONS = re.compile(r"shared/(?:reference|seed)|(?<!robot's )\bdeck\b", re.IGNORECASE)


def test_sources_cite_the_paper_not_the_developers_notes():
    files = [*_sources("planner"), *_sources("viz"), *sorted((ROOT / "planner" / "presets").glob("*.yaml"))]
    wrong = [f"{p.relative_to(ROOT).as_posix()}:{k}: {line.strip()}" for p in files
             for k, line in enumerate(p.read_text(encoding="utf-8").splitlines(), start=1)
             if _PRIVATE_CITATIONS.search(line)]
    assert len(files) > 40 and not wrong, "\n".join(wrong)


def test_lazy_exports_resolve_and_type_checkers_see_each_of_them():
    import planner

    tree = ast.parse((ROOT / "planner" / "__init__.py").read_text())
    seen = {}
    for block in tree.body:
        if _type_checking_block(block):
            for node in ast.walk(block):
                if isinstance(node, ast.ImportFrom):
                    seen.update({alias.name: node.module for alias in node.names})
    assert seen == planner._EXPORTS  # same names, from the same modules
    assert sorted(planner.__all__) == sorted([*planner._EXPORTS, "errors"])
    for name in planner.__all__:
        assert getattr(planner, name) is not None
    assert planner.errors.InputError.__module__ == "planner.errors"
