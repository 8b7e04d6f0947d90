"""The ``vibrogym`` command line: one subcommand per module in :mod:`vibrogym.commands`.

Each command module exposes ``add_parser(subparsers)`` (registers its sub-parser, with
kebab-case long flags only) and ``run(args) -> int`` (the exit code).

Exit status and messages:

* ``2``: an error the user can fix, printed as one line ``vibrogym <command>: error: ...``
  on stderr: bad arguments (argparse) and every :class:`vibrogym.errors.VibrogymError`
  (bad names, out-of-range values, unreadable files). ``--debug`` adds the traceback.
* ``2`` too, as one line naming the ``rl`` extra, when a package of that extra (torch,
  stable-baselines3, sb3-contrib) is missing where a command needs it (playing a saved
  agent, training); other missing modules are bugs.
* ``1``: any other exception, with its traceback: that is a bug, not a user error.
* ``130``: Ctrl-C. ``141`` (128 + SIGPIPE, what ``yes | head`` gives): the reader of stdout
  went away (``vibrogym leaderboard --format csv | head -3``); nothing is printed.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from vibrogym import __version__
from vibrogym.errors import VibrogymError

#: Subcommands in the order ``--help`` lists them (module names under vibrogym.commands).
COMMANDS = (
    "list",
    "evaluate",
    "bench",
    "leaderboard",
    "plot",
    "verify",
    "train",
    "convert",
    "payload-experiment",
    "beam-study",
)
#: Top-level modules of the ``rl`` extra (``pip install 'vibrogym[rl]'``).
RL_EXTRA = ("torch", "stable_baselines3", "sb3_contrib")
#: Exit status of a user error (as argparse uses for bad arguments).
USER_ERROR = 2
#: Exit status when stdout's reader closed the pipe (128 + SIGPIPE).
BROKEN_PIPE = 141


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (usage stays behind ``--help``)."""

    def error(self, message):
        self.exit(USER_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="vibrogym",
        description="Benchmark suite for active vibration control: envs, baselines, agents.",
    )
    parser.add_argument("--version", action="version", version=f"vibrogym {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of user errors too"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = importlib.import_module(f"vibrogym.commands.{name.replace('-', '_')}")
        p = module.add_parser(sub)
        # SUPPRESS: `vibrogym --debug CMD` and `vibrogym CMD --debug` both work
        p.add_argument(
            "--debug",
            action="store_true",
            default=argparse.SUPPRESS,
            help="show the traceback of user errors too",
        )
        p.set_defaults(_run=module.run)
    return parser


def _one_line(exc: BaseException) -> str:
    """The error message on one line (messages quoting YAML or paths may hold newlines)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not raise again
    (the recipe of Python's ``signal`` documentation, "Note on SIGPIPE")."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (tests)
        pass


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args._run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return BROKEN_PIPE
    except VibrogymError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"vibrogym {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return USER_ERROR
    except ModuleNotFoundError as exc:
        missing = (exc.name or "").split(".")[0]
        if missing not in RL_EXTRA:
            raise
        if args.debug:
            traceback.print_exc()
        print(
            f"vibrogym {args.command}: error: this needs {missing}, part of "
            f"the rl extra: pip install 'vibrogym[rl]'",
            file=sys.stderr,
        )
        return USER_ERROR


if __name__ == "__main__":
    sys.exit(main())
