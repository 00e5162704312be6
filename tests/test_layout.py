"""The house rules of the source tree, read from the sources (``ast``; only ``planner`` itself is imported).

* Rooms in layers (:data:`LAYERS`): every module of ``planner/`` belongs to a
  room (a subpackage, or one of the flat modules ``errors`` and ``pipeline``),
  asserted, so a module left out cannot escape the rules; a room imports only
  rooms of lower layers (at module level or inside functions), and rooms of
  one layer never import each other (``sampling`` and ``search`` share curves
  through ``model``). ``viz`` sits above ``check``. The README's Layout
  picture is this list.
* One adapter per outside library, named by file (:data:`ADAPTERS`).
* No private name (``_x``) is imported from another room (between the
  modules of one room it may be), nor between two modules of ``viz``.
* Imports inside functions only for optional extras and heavy native
  adapters (modules that load OMPL, fcl or scipy when imported, and viz);
  the rest are listed in :data:`LAZY_ALLOWED` with the reason, a list that
  may only shrink (a stale entry fails).
* ``viz`` depends on planner, never the reverse, except the command line,
  which loads it lazily for ``--rrd`` / ``--png``; ``viz`` never plans or
  checks collisions.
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

# the rooms of planner/, bottom to top; rooms in one tuple are siblings (neither imports the other)
LAYERS = (
    ("errors",),
    ("core",),
    ("model",),
    ("chain",),
    ("io",),  # file formats; below check, whose reports write themselves as GeoJSON (VerificationReport.to_geojson)
    ("check",),
    ("viz",),  # pictures and recordings: above check; planner reaches it only lazily from the command line
    ("sampling", "search", "smoothing"),  # stage 1, stage 2, and the smoothing of the paths either returns
    ("pipeline",),
    ("analysis", "matrices"),
    ("bench",),
    ("cli",),  # registers `trailer-planner bench`, so above bench
)
RANK = {room: k for k, layer in enumerate(LAYERS) for room in layer}
# the flat modules of planner/ that are rooms of their own (planner/__init__.py is the facade above all)
FLAT_ROOMS = {"errors", "pipeline"}

# where each outside library may be imported ("viz/": any module of viz)
ADAPTERS = {
    # OMPL's curves serve both stages (model), its planners stage 1 (sampling)
    "ompl": {"planner/model/omplcurves.py", "planner/sampling/tractor.py"},
    "fcl": {"planner/check/collision.py"},
    "rerun": {"viz/"},
    "matplotlib": {"viz/"},
}

# outside libraries a function may import: optional extras, and native libraries slow to load
OPTIONAL_EXTRAS = {"ezdxf", "dask", "distributed", "rerun", "matplotlib", "rosbags"}
HEAVY_NATIVE = {"ompl", "fcl", "scipy"}

# rooms allowed to reach viz/ or benchmarks/ lazily (inside a function)
LAZY_UPWARD = {"cli": {"viz"}}  # the command line draws, lazily

# why an import inside a function is still there (LAZY_ALLOWED)
_CYCLE = "at module level it would close an import cycle inside its room: cut the cycle, then hoist"
_NAME_CLASH = "the function rebinds the name or the module means something else by it: rename, then hoist"
_GUARDED = "inside a try of its own: check whether the guard is still needed, then hoist"
_PATCHED = "a test monkeypatches the name in its module; imported at module level it would miss the patch"
_COMMAND_START = ("the command line loads a subcommand's modules when it runs, so that trailer-planner --help "
                  "starts without numpy, shapely or the benchmark")

# imports of planner modules inside functions that are neither extras nor heavy adapters and that the
# restructuring could not hoist safely: "importer -> imported": why. Hoist one, delete its line; a stale line fails.
LAZY_ALLOWED: dict[str, str] = {
    "planner.analysis.follow -> planner.core.validate": _PATCHED,
    "planner.bench.checks -> planner.errors": _COMMAND_START,
    "planner.bench.command -> planner.bench.ompllog": _COMMAND_START,
    "planner.bench.command -> planner.bench.suite": _COMMAND_START,
    "planner.bench.command -> planner.bench.tables": _COMMAND_START,
    "planner.bench.command -> planner.core.files": _COMMAND_START,
    "planner.bench.command -> planner.core.outputs": _COMMAND_START,
    "planner.bench.scaling -> planner.chain.steering": _COMMAND_START,
    "planner.bench.scaling -> planner.model.vehicle": _COMMAND_START,
    "planner.bench.scenario -> planner.model.vehicle": _COMMAND_START,
    "planner.bench.suite -> planner.core.outputs": _COMMAND_START,
    "planner.bench.tasks -> planner.bench.checks": _COMMAND_START,
    "planner.bench.tasks -> planner.model.vehicle": _COMMAND_START,
    "planner.cli.args -> planner.core.files": _COMMAND_START,
    "planner.cli.args -> planner.core.outputs": _COMMAND_START,
    "planner.cli.args -> planner.io.geojson": _COMMAND_START,
    "planner.cli.main -> planner.chain.jackknife": _COMMAND_START,
    "planner.cli.main -> planner.chain.steering": _COMMAND_START,
    "planner.cli.main -> planner.chain.trajectory": _COMMAND_START,
    "planner.cli.main -> planner.core.choices": _COMMAND_START,
    "planner.cli.main -> planner.core.files": _COMMAND_START,
    "planner.cli.main -> planner.core.outputs": _COMMAND_START,
    "planner.cli.main -> planner.core.progress": _COMMAND_START,
    "planner.cli.main -> planner.core.validate": _COMMAND_START,
    "planner.cli.main -> planner.io.bagio": _COMMAND_START,
    "planner.cli.main -> planner.io.navpath": _COMMAND_START,
    "planner.cli.main -> planner.io.pathio": _COMMAND_START,
    "planner.cli.main -> planner.model.path": _COMMAND_START,
    "planner.cli.main -> planner.model.vehicle": _COMMAND_START,
    "planner.cli.matrix -> planner.cli.args": _COMMAND_START,
    "planner.cli.matrix -> planner.core.files": _COMMAND_START,
    "planner.cli.matrix -> planner.core.outputs": _COMMAND_START,
    "planner.cli.matrix -> planner.matrices.stations": _COMMAND_START,
    "planner.cli.outputs -> planner.core.files": _COMMAND_START,
    "planner.cli.outputs -> planner.io.bagio": _COMMAND_START,
    "planner.cli.outputs -> planner.io.dxf": _COMMAND_START,
    "planner.cli.outputs -> planner.io.navpath": _COMMAND_START,
    "planner.cli.outputs -> planner.io.pathio": _COMMAND_START,
    "planner.cli.swept -> planner.chain.steering": _COMMAND_START,
    "planner.cli.swept -> planner.core.files": _COMMAND_START,
    "planner.cli.swept -> planner.core.outputs": _COMMAND_START,
    "planner.cli.swept -> planner.core.validate": _COMMAND_START,
    "planner.cli.swept -> planner.io.geojson": _COMMAND_START,
    "planner.cli.swept -> planner.io.lineio": _COMMAND_START,
    "planner.cli.swept -> planner.io.pathio": _COMMAND_START,
    "planner.cli.swept -> planner.model.vehicle": _COMMAND_START,
    "planner.io.dxf -> planner.core.validate": _PATCHED,
    "planner.io.geojson -> planner.errors": _GUARDED,
}


def _sources(folder: str) -> list[Path]:
    """Every source file of a package, its subpackages included."""
    return sorted((ROOT / folder).rglob("*.py"))


def _room(path: Path) -> str | None:
    """The room a file belongs to: ``planner/io/mapio.py`` is in ``io``, ``viz/plots.py`` in ``viz``;
    None for ``planner/__init__.py``."""
    rel = path.relative_to(ROOT)
    if rel.parts[0] == "viz":
        return "viz"
    parts = rel.relative_to("planner").with_suffix("").parts
    if parts == ("__init__",):
        return None
    return parts[0]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _room_of_module(name: str) -> str | None:
    parts = name.split(".")
    if parts[0] == "viz":
        return "viz"
    if parts[0] != "planner" or len(parts) < 2:
        return None
    return parts[1]


def _type_checking_block(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _import_nodes(path: Path):
    """``(node, absolute module, names, at module level)`` for every import of a file.

    Imports under ``if TYPE_CHECKING:`` never run and are skipped. ``names`` are the imported names of a
    ``from`` import (empty for ``import x``).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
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
        top = id(node) in top_level
        if isinstance(node, ast.Import):
            out.extend((node, alias.name, [], top) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package_parts[:len(package_parts) - node.level + 1])
                if node.module:
                    out.append((node, f"{base}.{node.module}", [a.name for a in node.names], top))
                else:  # from . import x
                    out.extend((node, f"{base}.{alias.name}", [], top) for alias in node.names)
            elif node.module:
                names = [a.name for a in node.names]
                # from planner.io import mapio: a module
                out.append((node, node.module, names, top))
    return out


def _imports(path: Path) -> list[tuple[str, bool]]:
    """``(absolute module name, at module level)`` for every import of a file."""
    return [(name, top) for _, name, _, top in _import_nodes(path)]


def _targets(name: str, names: list[str]) -> list[str]:
    """The modules an import reaches: ``from planner.io import mapio`` reaches ``planner.io.mapio``."""
    if names and (ROOT / Path(*name.split("."))).is_dir():
        found = [f"{name}.{n}" for n in names
                 if (ROOT / Path(*name.split(".")) / f"{n}.py").is_file()
                 or (ROOT / Path(*name.split(".")) / n / "__init__.py").is_file()]
        if found:
            return found
    return [name]


def _room_graph() -> dict[str, set[tuple[str, str]]]:
    """room -> {(imported room, "file imports module")} over planner/ and viz/."""
    graph: dict[str, set[tuple[str, str]]] = {}
    for folder in ("planner", "viz"):
        for path in _sources(folder):
            room = _room(path)
            if room is None:
                continue
            deps = graph.setdefault(room, set())
            for _, name, names, _ in _import_nodes(path):
                for target in _targets(name, names):
                    other = _room_of_module(target)
                    if other is not None and other != room:
                        deps.add((other, f"{path.relative_to(ROOT).as_posix()} imports {target}"))
    return graph


def test_every_module_belongs_to_a_room():
    rooms = sorted({_room(p) for p in _sources("planner")} - {None})
    unplaced = [r for r in rooms if r not in RANK]
    assert not unplaced, f"modules or subpackages of planner/ in no layer of LAYERS: {unplaced}"
    flat = sorted(p.stem for p in (ROOT / "planner").glob("*.py") if p.stem != "__init__")
    assert flat == sorted(FLAT_ROOMS), f"flat modules of planner/ beside the rooms: {flat}"
    missing = [r for r in RANK if r != "viz" and not ((ROOT / "planner" / f"{r}.py").is_file()
                                                       or (ROOT / "planner" / r / "__init__.py").is_file())]
    assert not missing, f"LAYERS names rooms that do not exist: {missing}"
    assert len(RANK) == sum(len(layer) for layer in LAYERS), "a room named twice in LAYERS"


def test_rooms_import_only_rooms_below():
    wrong = []
    for room, deps in sorted(_room_graph().items()):
        for other, where in sorted(deps):
            if other not in RANK:
                wrong.append(f"{where} (room {other} is in no layer)")
            elif RANK[other] == RANK[room]:
                wrong.append(f"{where} (siblings {room} and {other})")
            elif RANK[other] > RANK[room] and not (other == "viz" and room in LAZY_UPWARD):
                wrong.append(f"{where} (upwards: {room} below {other})")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_private_name_crosses_rooms():
    wrong = []
    for folder in ("planner", "viz"):
        for path in _sources(folder):
            here = _module_name(path)
            for node, name, names, _ in _import_nodes(path):
                if not isinstance(node, ast.ImportFrom) or _room_of_module(name) is None:
                    continue
                private = [n for n in names if n.startswith("_") and not n.startswith("__")]
                if not private:
                    continue
                across = (_room_of_module(name) != _room_of_module(here)
                          or (folder == "viz" and name != here))
                if across:
                    wrong.append(f"{path.relative_to(ROOT).as_posix()}:{node.lineno} takes {private} from {name}")
    assert not wrong, "private names imported across rooms (make them public):\n" + "\n".join(wrong)


def _heavy_modules() -> set[str]:
    """Modules that load a heavy native library or an optional extra when imported (at module level, directly or
    through other modules)."""
    top_imports = {}
    for folder in ("planner", "viz"):
        for path in _sources(folder):
            top_imports[_module_name(path)] = [t for _, name, names, top in _import_nodes(path) if top
                                               for t in _targets(name, names)]
    heavy = {m for m, deps in top_imports.items()
             if any(d.split(".")[0] in HEAVY_NATIVE | OPTIONAL_EXTRAS for d in deps)}
    heavy |= {m for m in top_imports if m.startswith("viz")}
    grew = True
    while grew:
        grew = False
        for m, deps in top_imports.items():
            if m not in heavy and any(d in heavy for d in deps):
                heavy.add(m)
                grew = True
    return heavy


def _lazy_internal_imports() -> dict[str, int]:
    """"importer -> imported": count, for the imports of planner modules inside planner's functions that load
    neither a heavy native library nor an extra."""
    heavy = _heavy_modules()
    found: dict[str, int] = {}
    for path in _sources("planner"):
        here = _module_name(path)
        for _, name, names, top in _import_nodes(path):
            if top:
                continue
            for target in _targets(name, names):
                head = target.split(".")[0]
                if head in ("viz", "benchmarks") or head in OPTIONAL_EXTRAS | HEAVY_NATIVE:
                    continue
                if head != "planner" or target in heavy or target == "planner":
                    continue
                key = f"{here} -> {target}"
                found[key] = found.get(key, 0) + 1
    return found


def test_imports_inside_functions_are_for_extras_and_heavy_adapters():
    found = _lazy_internal_imports()
    unexplained = sorted(set(found) - set(LAZY_ALLOWED))
    stale = sorted(set(LAZY_ALLOWED) - set(found))
    assert not unexplained, ("imports inside functions that load neither an extra nor a heavy adapter "
                             "(import at module level):\n" + "\n".join(unexplained))
    assert not stale, "LAZY_ALLOWED lists imports that are gone (delete these lines):\n" + "\n".join(stale)


def test_the_lazy_allow_list_says_why():
    assert all(reason.strip() for reason in LAZY_ALLOWED.values())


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
    named = {a for a in allowed if not a.endswith("/")}
    assert named <= users, f"{library}: adapters that no longer import it: {sorted(named - users)}"


def test_planner_reaches_viz_and_benchmarks_only_lazily_from_the_cli():
    wrong = []
    for path in _sources("planner"):
        for name, top in _imports(path):
            head = name.split(".")[0]
            if head in ("viz", "benchmarks") and (top or head not in LAZY_UPWARD.get(_room(path) or "", ())):
                wrong.append(f"{path.relative_to(ROOT).as_posix()} imports {name}"
                             f"{' at import time' if top else ''}")
    assert not wrong, wrong


def test_viz_draws_and_the_library_computes():
    # pictures and recordings share their style, not each other's code
    deps = {name for name, _ in _imports(ROOT / "viz" / "plots.py")}
    assert "viz.recording" not in deps
    reached = {t for p in _sources("viz") for _, name, names, _ in _import_nodes(p) for t in _targets(name, names)}
    wrong = sorted(t for t in reached if _room_of_module(t) in ("sampling", "search", "pipeline")
                   or t == "planner.check.collision")
    assert not wrong, f"viz must not plan or check collisions: {wrong}"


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
