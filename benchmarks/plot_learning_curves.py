"""The validation learning curves of agent families as a PNG (for ``docs/agents.md``).

Reads each agent directory's ``learning_curve.json`` (written by ``vibrogym train
--task``) and draws, per family (``agent.json``'s name), the median validation score over
the training seeds against env steps with the band between the 25th and 75th percentiles
(:func:`vibrogym.evaluation.html_report.validation_bands`, the same chart as the HTML
leaderboard's).

Usage: ``python benchmarks/plot_learning_curves.py --output docs/PNG --title TEXT DIR ...``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vibrogym.agents.saved_agent import SavedAgent
from vibrogym.evaluation.html_report import validation_bands, validation_figure
from vibrogym.agents.submission import agent_label


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--title", default="validation score during training")
    p.add_argument("dirs", nargs="+", type=Path)
    args = p.parse_args(argv)
    agents = {}
    for d in args.dirs:
        a = SavedAgent.load(d)
        agents[agent_label(a.name, a.seed)] = str(d)
    bands, missing = validation_bands(agents)
    if missing:
        print(f"no learning_curve.json: {', '.join(missing)}", file=sys.stderr)
    fig = validation_figure(bands, args.title)
    if fig is None:
        print("nothing to plot", file=sys.stderr)
        return 1
    fig.savefig(args.output)
    for family, b in sorted(bands.items()):
        print(
            f"{family}: {b['seeds']} seeds, median at the last step {b['median'][-1]:.4g} "
            f"(IQR {b['q25'][-1]:.4g}-{b['q75'][-1]:.4g})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
