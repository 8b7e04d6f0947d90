"""The ``vibrogym`` command line: one subcommand per module in :mod:`vibrogym.commands`.

Each command module exposes ``add_parser(subparsers)`` (registers its sub-parser, with
kebab-case long flags only) and ``run(args) -> int`` (the exit code). Errors a user can fix
(bad names, out-of-range values, missing files) print one line to stderr and exit with 2;
Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from vibrogym import __version__

#: Subcommands in the order ``--help`` lists them (module names under vibrogym.commands).
COMMANDS = ("list", "evaluate", "bench", "leaderboard", "plot", "train", "payload-experiment",
            "beam-study")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vibrogym",
        description="Benchmark suite for active vibration control: envs, baselines, agents.")
    parser.add_argument("--version", action="version", version=f"vibrogym {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = importlib.import_module(f"vibrogym.commands.{name.replace('-', '_')}")
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except (ValueError, TypeError, FileNotFoundError, KeyError) as exc:
        print(f"vibrogym {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
