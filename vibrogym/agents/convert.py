"""Convert legacy agent directories (pickled SB3 ``model.zip``) to the safe format.

.. code-block:: console

    python -m vibrogym.agents.convert --trust-agent DIR [DIR ...] [--keep-legacy]

Converting loads the legacy model, which unpickles it: run it only on agents you trust
(hence the required ``--trust-agent``). Afterwards the directory loads without any
unpickling (:func:`vibrogym.agents.saved_agent.convert_agent`). ``vibrogym convert
--trust-agent DIR`` does the same, and also converts rl-zoo3 runs and SB3 archives
(:mod:`vibrogym.commands.convert`).
"""

from __future__ import annotations

import argparse
import sys

from vibrogym.agents.saved_agent import convert_agent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m vibrogym.agents.convert", description=__doc__.splitlines()[0]
    )
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="legacy agent directories")
    parser.add_argument(
        "--trust-agent",
        action="store_true",
        help="required: loading a legacy model.zip unpickles (runs) its code",
    )
    parser.add_argument("--keep-legacy", action="store_true", help="keep model.zip beside")
    args = parser.parse_args(argv)
    try:
        for d in args.dirs:
            agent = convert_agent(d, trust=args.trust_agent, keep_legacy=args.keep_legacy)
            print(f"{d}: safe format (format_version {agent.metadata['format_version']})")
    except ValueError as exc:
        print(f"convert: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
