"""The project's one YAML loader for data it does not trust: suites, tasks, sweep plans,
agent configs and ``--option`` values.

PyYAML's ``SafeLoader`` builds only plain data (never code); on top of it
:func:`load_yaml` caps the text size (:data:`MAX_YAML_BYTES`), the aliases
(:data:`MAX_YAML_ALIASES`), the nodes once aliases are expanded (:data:`MAX_YAML_NODES`: a
"billion laughs" alias bomb of a few hundred bytes expands to gigabytes) and the nesting
depth (:data:`vibrogym.untrusted.MAX_DEPTH`), all before any Python object is built; it
refuses duplicate keys, flattens merge keys (``<<: *base``) and reads ``1e6`` as a float
(YAML 1.1 needs a dot). Errors are one :class:`YAMLInputError` line with the line and
column, never the offending text.

It sits below agents, evaluation and tasks (it imports only :mod:`vibrogym.errors` and
:mod:`vibrogym.untrusted`), so each of them reads YAML without an import cycle.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from vibrogym.errors import ParameterError
from vibrogym.untrusted import MAX_DEPTH, UntrustedFileError, read_bytes

__all__ = ["MAX_YAML_ALIASES", "MAX_YAML_BYTES", "MAX_YAML_NODES", "YAMLInputError", "load_yaml"]


class YAMLInputError(ParameterError):
    """A YAML text is malformed or over one of the caps."""


#: Largest text :func:`load_yaml` parses (bytes); the bundled suites and configs are < 10 kB.
MAX_YAML_BYTES = 1 << 20
#: Most aliases (``*name``) one document may use.
MAX_YAML_ALIASES = 256
#: Most nodes the document may have once every alias is expanded (a 675-byte alias bomb
#: expands to ~10^9); the bundled suites have a few hundred.
MAX_YAML_NODES = 100_000


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e6`` as a float, rejects duplicate mapping keys, counts
    aliases (see :data:`MAX_YAML_ALIASES`) and refuses nesting past
    :data:`vibrogym.untrusted.MAX_DEPTH` before it recurses further."""

    aliases = 0
    depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_YAML_ALIASES:
                raise YAMLInputError(
                    f"more than {MAX_YAML_ALIASES} YAML aliases; a config needs "
                    f"few or none (refused as a possible alias bomb)"
                )
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:
                raise YAMLInputError(f"the YAML nests deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # ``<<: *base`` (flattened below)
                continue
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                line = key_node.start_mark.line + 1
                raise YAMLInputError(f"duplicate key {key!r} at line {line}")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d[\d_]*)[eE][-+]?\d+$"),  # 1e6, -2E-3: YAML 1.1 needs a dot
    list("-+0123456789"),
)


def _expanded_nodes(root) -> int:
    """Node count of a composed YAML graph with every alias expanded (memoised per node)."""
    memo: dict[int, int] = {}

    def count(node) -> int:
        if id(node) in memo:
            return memo[id(node)]
        memo[id(node)] = MAX_YAML_NODES + 1  # a cycle (recursive alias) counts as too big
        n = 1
        if isinstance(node, yaml.MappingNode):
            n += sum(count(k) + count(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            n += sum(count(v) for v in node.value)
        memo[id(node)] = n = min(n, MAX_YAML_NODES + 1)
        return n

    return count(root)


def _read_text(path: Path) -> str:
    """A YAML file's text (a regular file, size-capped); errors never quote its content."""
    try:
        data = read_bytes(path, max_bytes=MAX_YAML_BYTES, what="YAML file")
    except UntrustedFileError as exc:
        raise YAMLInputError(str(exc)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise YAMLInputError(f"YAML file {str(path)!r} is not UTF-8 text") from None


def load_yaml(path_or_text, constructors: dict | None = None) -> Any:
    """Parse YAML safely (a :class:`~pathlib.Path` is read, a ``str`` is the text itself).

    Size, alias and expanded-node caps (:data:`MAX_YAML_BYTES`, :data:`MAX_YAML_ALIASES`,
    :data:`MAX_YAML_NODES`) are enforced before any Python object is built. Syntax errors
    give the line and column, never the offending text.

    ``constructors``: ``{tag: constructor(loader, node)}`` added to the safe loader for this
    call only, for a file format with a tag of its own that is plain data (e.g.
    :mod:`vibrogym.agents.zoo` builds rl-zoo3's ``OrderedDict`` tag as a dict); a
    constructor builds plain data and may raise ``yaml.constructor.ConstructorError``.
    """
    loader_class = _Loader
    if constructors:
        table = {**_Loader.yaml_constructors, **constructors}

        class _ExtendedLoader(_Loader):
            yaml_constructors = table

        loader_class = _ExtendedLoader
    text = _read_text(path_or_text) if isinstance(path_or_text, Path) else path_or_text
    if len(text.encode("utf-8", "surrogatepass")) > MAX_YAML_BYTES:
        raise YAMLInputError(f"YAML text is larger than {MAX_YAML_BYTES} bytes")
    loader = loader_class(text)  # noqa: S506 (SafeLoader subclass)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_nodes(node) > MAX_YAML_NODES:
            raise YAMLInputError(
                f"the YAML expands to more than {MAX_YAML_NODES} nodes through "
                f"its aliases (refused as a possible alias bomb)"
            )
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise YAMLInputError(f"not valid YAML{where}: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise YAMLInputError(f"not valid YAML ({type(exc).__name__})") from None
    finally:
        loader.dispose()
