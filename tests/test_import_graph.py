"""The import graph of the package between its subpackages has no cycle, and the layers
keep to their contracts.

Read from the source with :mod:`ast` (nothing is imported): a module's node is its
subpackage (``vibrogym.plants.beam.fem`` -> ``plants``; a top-level module such as
``vibrogym.errors`` is a node of its own). Module-level imports (also those inside a
top-level ``if`` / ``try``) must form an acyclic graph: that is what makes ``import`` order
safe. Imports inside functions may point upwards only where :data:`LAZY_UPWARD` lists them
(with the reason; today none); the test fails when a new upward edge appears *or* a listed
one is gone (so the list stays true, see ``docs/contributing.md``).

The contracts between layers (issue 32), each with a self-test on a planted violation: no
private name of another subpackage, neither imported (``from x import _y``) nor read as a
module attribute (``S._y``, :func:`private_reads`); no ``.core`` outside ``vibrogym/envs/``
(:func:`core_reads`); no env-id literal outside ``vibrogym/envs/catalog.py``
(:func:`env_id_literals`, which says what counts).
"""

import ast
import graphlib
import re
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
            yield from (
                (f"{st.module}.{a.name}" if st.module == "vibrogym" else st.module, st.lineno)
                for a in st.names
            )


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
    return sorted(
        f"{a}:{line} -> {b}" for (a, b), line in edges.items() if (_node(a), _node(b)) in pairs
    )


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
            if (
                isinstance(st, ast.ImportFrom)
                and st.level == 0
                and st.module
                and st.module.startswith("vibrogym")
                and _node(st.module) != _node(me)
            ):
                bad += [
                    f"{me}:{st.lineno} {st.module}.{a.name}"
                    for a in st.names
                    if a.name.startswith("_") and not a.name.endswith("__")
                ]
    assert bad == []


# --------------------------------------------------------------------------- contracts
# The checks below read the package's source with ast, as the graph walk does; each takes one
# module's name and text, so the self-tests plant a violation in a string.

#: An env id (``vibrogym/<Name>-v<k>``) or the start of one (``vibrogym/<Name>``,
#: ``vibrogym/<Name>-v``): what code branches on when it names an env.
ENV_ID_LITERAL = re.compile(r"^vibrogym/[A-Z][A-Za-z0-9]*(?:-v\d*)?$")


def _is_module(name: str) -> bool:
    """Whether ``name`` (``vibrogym.x.y``) is a module or package of the source tree."""
    rel = ROOT.joinpath(*name.split("."))
    return rel.with_suffix(".py").is_file() or (rel / "__init__.py").is_file()


def _package_of(module: str) -> list[str]:
    """The package a module's relative imports start from (a package is its own)."""
    parts = module.split(".")
    return parts if ROOT.joinpath(*parts, "__init__.py").is_file() else parts[:-1]


def _module_names(tree, me: str) -> dict[str, str]:
    """Names a module binds to modules of the package: ``import vibrogym.x.y as S`` binds
    ``S``, ``import vibrogym.x.y`` binds ``vibrogym``, ``from vibrogym.x import y [as z]``
    binds ``y`` (``z``) where ``vibrogym.x.y`` is a module; relative imports likewise. Any
    scope: a name bound to a module inside a function reads that module as well."""
    out = {}
    for st in ast.walk(tree):
        if isinstance(st, ast.Import):
            for a in st.names:
                if a.name.split(".")[0] == "vibrogym":
                    out[a.asname or "vibrogym"] = a.name if a.asname else "vibrogym"
        elif isinstance(st, ast.ImportFrom):
            base = st.module or ""
            if st.level:
                pkg = _package_of(me)
                base = ".".join(pkg[: len(pkg) - st.level + 1] + ([st.module] if st.module else []))
            if base.split(".")[0] == "vibrogym":
                out.update(
                    {
                        a.asname or a.name: f"{base}.{a.name}"
                        for a in st.names
                        if _is_module(f"{base}.{a.name}")
                    }
                )
    return out


def _module_of(expr, names: dict[str, str]) -> str | None:
    """The package module an expression denotes (``S``, ``vibrogym.evaluation.suites``), or
    None when it is not a module."""
    if isinstance(expr, ast.Name):
        return names.get(expr.id)
    if isinstance(expr, ast.Attribute):
        base = _module_of(expr.value, names)
        if base is not None and _is_module(f"{base}.{expr.attr}"):
            return f"{base}.{expr.attr}"
    return None


def private_reads(me: str, source: str) -> list[str]:
    """``module._name`` reads of another subpackage's private names in ``source`` (module
    ``me``): the attribute read directly on a module object (``S._fail`` after
    ``from vibrogym.evaluation import suites as S``, ``vibrogym.tasks.spec._NAME``). Dunders
    (``__version__``) are public; reads within one subpackage are its own business."""
    tree = ast.parse(source)
    names = _module_names(tree, me)
    out = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and node.attr.startswith("_")
            and not (node.attr.startswith("__") and node.attr.endswith("__"))
        ):
            owner = _module_of(node.value, names)
            if owner is not None and _node(owner) != _node(me):
                out.append(f"{me}:{node.lineno} {owner}.{node.attr}")
    return out


def core_reads(me: str, source: str) -> list[str]:
    """Reads of an attribute named ``core`` in ``source`` (module ``me``) outside
    ``vibrogym/envs/``.

    In this package ``core`` is the envs' simulation core (``env.unwrapped.core``: its
    arrays, its configuration, its hidden truth); outside ``envs/`` an env is read through
    its public adapters (:class:`vibrogym.envs.adapters.CoreEnv`: ``episode_steps``,
    ``config``, the design interface and ``OracleAccess``). Any attribute of that name
    counts, whatever the object: a module outside ``envs/`` that wants an attribute called
    ``core`` of its own picks another name, so the check needs no type inference.
    """
    if me == "vibrogym.envs" or me.startswith("vibrogym.envs."):
        return []
    return [
        f"{me}:{node.lineno}"
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.Attribute) and node.attr == "core"
    ]


def env_id_literals(me: str, source: str) -> list[str]:
    """String constants in ``source`` (module ``me``) whose whole value is an env id or the
    start of one (:data:`ENV_ID_LITERAL`), outside ``vibrogym/envs/catalog.py``.

    What counts: any string constant of the code (a comparison, a ``startswith`` argument, a
    dict key, a ``gym.make`` argument, a default, a module constant, a part of an f-string):
    each ties that code to one env and one version, which the catalog alone should hold
    (bumping ``-v1`` to ``-v2`` changes one file; code that studies one env names it by
    :func:`vibrogym.envs.catalog.id_of`, code that branches on the env reads the entry's
    capabilities). What does not: a string that is a statement of its own (a docstring, also
    an attribute docstring), where ids are documentation, and comments (not in the tree);
    an id inside a longer string (an error message's example, ``"an env id like
    'vibrogym/InvertedL-v1'"``) is prose, not a reference.
    """
    if me == "vibrogym.envs.catalog":
        return []
    tree = ast.parse(source)
    docs = {
        id(st.value)
        for st in ast.walk(tree)
        if isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant)
    }
    return [
        f"{me}:{node.lineno}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and id(node) not in docs
        and ENV_ID_LITERAL.match(node.value)
    ]


def _package_findings(check) -> list[str]:
    return [
        hit
        for path in sorted(PKG.rglob("*.py"))
        for hit in check(_module_name(path), path.read_text())
    ]


def test_no_private_module_attributes_read_across_subpackages():
    """What :func:`test_no_private_names_imported_across_subpackages` asks of ``from``
    imports, for attribute reads: no ``S._helper`` of another subpackage's module (the
    suites' validators were read so before issue 32; they are :mod:`vibrogym.schema`'s
    public functions now)."""
    assert _package_findings(private_reads) == []


def test_no_core_read_outside_the_envs():
    assert _package_findings(core_reads) == []


def test_no_env_id_literal_outside_the_catalog():
    assert _package_findings(env_id_literals) == []


def test_the_contract_checks_find_planted_violations():
    """The checkers themselves, each on a planted violation and on its allowed twin."""
    planted = (
        "from vibrogym.evaluation import suites as S\n"
        "import vibrogym.tasks.spec as T\nimport vibrogym.evaluation.store\n"
        "def f(x):\n    from vibrogym import schema\n"
        "    return S._fail, T._NAME, vibrogym.evaluation.store._CHECKED, schema.fail, "
        "S.__name__, x._private\n"
    )
    assert private_reads("vibrogym.tasks.x", planted) == [
        "vibrogym.tasks.x:6 vibrogym.evaluation.suites._fail",
        "vibrogym.tasks.x:6 vibrogym.evaluation.store._CHECKED",
    ]
    assert private_reads("vibrogym.evaluation.x", planted) == [
        "vibrogym.evaluation.x:6 vibrogym.tasks.spec._NAME"
    ]
    relative = "from . import suites\nsuites._fail\nfrom ..tasks import spec\nspec._NAME\n"
    assert private_reads("vibrogym.evaluation.x", relative) == [
        "vibrogym.evaluation.x:4 vibrogym.tasks.spec._NAME"
    ]
    reads = "n = env.unwrapped.core.episode_steps\nm = env.unwrapped.episode_steps\n"
    assert core_reads("vibrogym.agents.x", reads) == ["vibrogym.agents.x:1"]
    assert core_reads("vibrogym.envs.x", reads) == []
    code = (
        '"""Docstring: gym.make("vibrogym/InvertedL-v1")."""\n'
        'A = "vibrogym/InvertedL-v1"  # a comment: "vibrogym/AMBSpindle-v1"\n'
        '"""An attribute docstring: vibrogym/AMBSpindle-v1."""\n'
        "def f(env, k):\n"
        '    """vibrogym/AMBSpindle-v1"""\n'
        '    if env.spec.id.startswith("vibrogym/ViscoelasticBeam"):\n'
        '        return {"vibrogym/AMBSpindle-v1": 1}, f"vibrogym/AMBSpindle-v{k}"\n'
        "    raise ValueError(\"an env id like 'vibrogym/InvertedL-v1'\")\n"
    )
    assert env_id_literals("vibrogym.baselines.x", code) == [
        "vibrogym.baselines.x:2",
        "vibrogym.baselines.x:6",
        "vibrogym.baselines.x:7",
        "vibrogym.baselines.x:7",
    ]
    assert env_id_literals("vibrogym.envs.catalog", code) == []
