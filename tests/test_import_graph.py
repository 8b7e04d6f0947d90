"""The import graph of the package between its subpackages has no cycle.

Read from the source with :mod:`ast` (nothing is imported): a module's node is its
subpackage (``vibrogym.plants.beam.fem`` -> ``plants``; a top-level module such as
``vibrogym.errors`` is a node of its own). Module-level imports (also those inside a
top-level ``if`` / ``try``) must form an acyclic graph: that is what makes ``import`` order
safe. Imports inside functions may point upwards only where :data:`LAZY_UPWARD` lists them
(with the reason); the test fails when a new upward edge appears *or* a listed one is gone
(so the list stays true, see ``docs/contributing.md``).
"""

import ast
import graphlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "vibrogym"

#: ``(importing module, imported module)`` edges inside functions that point against the
#: module-level layering (commands > tasks > evaluation > agents / baselines > envs > plants),
#: each a deliberate lazy import with its reason. Empty since issue 32: the import graph with
#: every function-level import is acyclic too. The former entries went away by moving what
#: the lower layer needed below it: the config validators and canonical JSON to
#: :mod:`vibrogym.schema`, the metrics and episode scoring to :mod:`vibrogym.scoring`, the
#: agent directory's path and digest and the submission labels to ``vibrogym.agents``; a
#: task is passed in (``Task.learner_env_kwargs``, ``check_agent(..., task=...)``,
#: ``Task.split``, ``Task.training_note``) instead of being imported. Add an entry only with
#: the reason no such move works.
LAZY_UPWARD: set[tuple[str, str]] = set()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _node(module: str) -> str:
    """The graph node of a module: its subpackage, or itself when it is a top-level module."""
    parts = module.split(".")
    if len(parts) == 1:
        return module
    return ".".join(parts[:2])


def _imports(statements):
    for st in statements:
        if isinstance(st, ast.Import):
            yield from ((a.name, st.lineno) for a in st.names)
        elif isinstance(st, ast.ImportFrom) and st.level == 0 and st.module:
            # "from vibrogym import baselines" imports the submodule vibrogym.baselines
            yield from ((f"{st.module}.{a.name}" if st.module == "vibrogym" else st.module,
                         st.lineno) for a in st.names)


def _module_level(tree):
    """Statements run at import: the body, and the bodies of top-level if/try blocks."""
    todo = list(tree.body)
    while todo:
        st = todo.pop()
        yield st
        if isinstance(st, (ast.If, ast.Try)):
            todo += st.body + st.orelse + getattr(st, "finalbody", [])
            todo += [s for h in getattr(st, "handlers", []) for s in h.body]


def _edges(module_level: bool) -> dict[tuple[str, str], int]:
    """``{(importer, imported module): line}`` of the package's own imports."""
    edges = {}
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        statements = _module_level(tree) if module_level else ast.walk(tree)
        for target, line in _imports(statements):
            if target.split(".")[0] == "vibrogym":
                edges.setdefault((_module_name(path), target), line)
    return edges


def _cycle(edges) -> list[str] | None:
    graph = {}
    for a, b in edges:
        if _node(a) != _node(b):
            graph.setdefault(_node(a), set()).add(_node(b))
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as exc:
        return exc.args[1]
    return None


def _where(edges, cycle):
    pairs = set(zip(cycle[1:], cycle[:-1])) | set(zip(cycle[:-1], cycle[1:]))
    return sorted(f"{a}:{line} -> {b}" for (a, b), line in edges.items()
                  if (_node(a), _node(b)) in pairs)


def test_module_level_imports_have_no_cycle_between_subpackages():
    edges = _edges(module_level=True)
    assert len(edges) > 100  # the walk saw the package
    cycle = _cycle(edges)
    assert cycle is None, (cycle, _where(edges, cycle))


def test_lazy_imports_point_upwards_only_where_listed():
    edges = _edges(module_level=False)
    upward = {e for e in edges if e in LAZY_UPWARD}
    assert upward == LAZY_UPWARD, f"listed but gone: {sorted(LAZY_UPWARD - upward)}"
    rest = {e: line for e, line in edges.items() if e not in LAZY_UPWARD}
    cycle = _cycle(rest)
    assert cycle is None, (cycle, _where(rest, cycle))


def test_the_walk_finds_a_planted_cycle():
    """The checker itself: a back edge plants -> envs closes envs -> plants."""
    edges = _edges(module_level=True)
    assert _cycle(edges) is None
    cycle = _cycle({**edges, ("vibrogym.plants.linear", "vibrogym.envs.catalog"): 1})
    assert cycle is not None and set(cycle) == {"vibrogym.plants", "vibrogym.envs"}


def test_no_private_names_imported_across_subpackages():
    """``from vibrogym.x.y import _private`` only within the same subpackage (dunders such
    as ``__version__`` are public)."""
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        me = _module_name(path)
        for st in ast.walk(ast.parse(path.read_text())):
            if isinstance(st, ast.ImportFrom) and st.level == 0 and st.module \
                    and st.module.startswith("vibrogym") and _node(st.module) != _node(me):
                bad += [f"{me}:{st.lineno} {st.module}.{a.name}" for a in st.names
                        if a.name.startswith("_") and not a.name.endswith("__")]
    assert bad == []
