"""Which code produced a board: the package version and the plugins of its rows.

A plugin controller's jobs carry its provenance (``controller.plugin``: the distribution or
module and its version, :meth:`vibrogym.evaluation.suites.ControllerSpec.with_provenance`),
so a board read back from the store knows which plugins produced it, whatever is installed
where it is rendered. :func:`collect` gathers them from stored rows; :func:`line` is the
sentence the Markdown and HTML boards print (:mod:`.task_board`, :mod:`.leaderboard`).
(:mod:`.provenance` is the other provenance: which machine and code computed each row.)
"""

from __future__ import annotations

__all__ = ["collect", "line"]


def collect(plugins: dict, row) -> None:
    """Add a stored row's plugin (``{"name", "version"}`` under its config's
    ``controller.plugin``) to ``plugins`` (label -> provenance); a built-in row adds none."""
    controller = (row.config or {}).get("controller") or {}
    found = controller.get("plugin") if isinstance(controller, dict) else None
    if isinstance(found, dict):
        plugins[row.controller] = {
            "name": str(found.get("name", "?")),
            "version": str(found.get("version", "?")),
        }


def line(plugins: dict) -> str:
    """``Produced by vibrogym X (built-in controllers only)`` or ``... plus plugins: NAME
    VERSION (labels); ...``, from :func:`collect`'s ``plugins``."""
    from vibrogym import __version__

    if not plugins:
        return f"Produced by vibrogym {__version__} (built-in controllers only)."
    by_plugin: dict[tuple, list] = {}
    for label, p in sorted(plugins.items()):
        by_plugin.setdefault((p["name"], p["version"]), []).append(label)
    shown = "; ".join(
        f"{name} {version} ({', '.join(labels)})"
        for (name, version), labels in sorted(by_plugin.items())
    )
    return f"Produced by vibrogym {__version__} plus plugins: {shown}."
