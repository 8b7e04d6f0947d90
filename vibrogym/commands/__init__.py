"""Subcommands of the ``vibrogym`` CLI (see :mod:`vibrogym.cli`)."""
