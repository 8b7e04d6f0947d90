"""Numpydoc on the public surface: every callable exported in ``__all__`` of the
(sub)packages below documents each of its parameters in a ``Parameters`` section (classes:
``Parameters`` or, for dataclasses, ``Attributes``) and, for a function that returns a
value, has a ``Returns`` (or ``Yields``) section.

Parsed by a small regex over numpydoc's layout (a section title underlined with dashes, then
``name : type`` lines), so no numpydoc dependency. ``vibrogym.agents`` is left out here (its
docstrings are in flux on another branch).
"""

import ast
import importlib
import inspect
import re
import textwrap

import pytest

#: The subpackages' ``__init__`` exports; ``vibrogym.identification`` exports nothing from
#: its ``__init__`` (importing one method must not import all), so its modules' ``__all__``.
PACKAGES = (
    "vibrogym.baselines",
    "vibrogym.evaluation",
    "vibrogym.tasks",
    "vibrogym.plants",
    "vibrogym.identification.excitation",
    "vibrogym.identification.frequency_subspace",
    "vibrogym.identification.lvq",
    "vibrogym.identification.pbsid",
    "vibrogym.identification.rls",
    "vibrogym.identification.spectral",
)

NAME = r"[A-Z][A-Za-z ]+"  # a section title, underlined with dashes on the next line
SECTION = re.compile(
    rf"^(?P<title>{NAME})\n-{{3,}}\n(?P<body>.*?)(?=^{NAME}\n-{{3,}}\n|\Z)", re.M | re.S
)


def sections(doc: str) -> dict[str, str]:
    """``{title: body}`` of a numpydoc docstring."""
    return {m["title"]: m["body"] for m in SECTION.finditer(inspect.cleandoc(doc))}


def documented_names(body: str) -> set[str]:
    """Names a Parameters / Attributes body documents: ``a, b : type`` or ``a`` at the start
    of an unindented line (``*args`` / ``**kwargs`` with their stars stripped)."""
    names = set()
    for line in body.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ")[0] if " : " in line else line.strip()
            names |= {n.strip().lstrip("*") for n in head.split(",")}
    return names


def exported():
    for pkg in PACKAGES:
        module = importlib.import_module(pkg)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if callable(obj) and not isinstance(obj, type(re)):
                yield f"{pkg}.{name}", obj


def _parameters(obj) -> list[str]:
    if getattr(obj, "_is_protocol", False):
        return []  # a typing.Protocol: a structural type, never constructed
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values() if p.name not in ("self", "cls")]


def _returns_a_value(func) -> bool:
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError):
        return False
    body = tree.body[0]
    nested = {
        id(n)
        for f in ast.walk(body)
        if f is not body and isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for n in ast.walk(f)
    }
    return any(
        isinstance(n, (ast.Return, ast.Yield))
        and getattr(n, "value", None) is not None
        and id(n) not in nested
        for n in ast.walk(body)
    )


def _own_doc(obj) -> str:
    doc = obj.__doc__ or ""
    if isinstance(obj, type) and doc.startswith(f"{obj.__name__}("):
        return ""  # the signature a dataclass writes when the class has no docstring
    return doc


@pytest.mark.parametrize("qualname, obj", list(exported()), ids=[q for q, _ in exported()])
def test_exported_callable_has_numpydoc_sections(qualname, obj):
    doc = _own_doc(obj)
    assert doc.strip(), f"{qualname}: no docstring"
    found = sections(doc)
    params = _parameters(obj)
    if params:
        titles = ("Parameters", "Attributes") if isinstance(obj, type) else ("Parameters",)
        body = "".join(found.get(t, "") for t in titles)
        assert body, f"{qualname}: no {' / '.join(titles)} section"
        missing = [p for p in params if p not in documented_names(body)]
        assert not missing, f"{qualname}: parameters not documented: {missing}"
    if not isinstance(obj, type) and _returns_a_value(obj):
        assert {"Returns", "Yields"} & set(found), f"{qualname}: no Returns section"


def test_the_parser_reads_numpydoc():
    doc = """Summary.

    Parameters
    ----------
    a, b : float
        Two numbers.
    **kwargs
        More.

    Returns
    -------
    float
    """
    s = sections(doc)
    assert set(s) == {"Parameters", "Returns"}
    assert documented_names(s["Parameters"]) == {"a", "b", "kwargs"}
    assert sections("Summary only.") == {}
