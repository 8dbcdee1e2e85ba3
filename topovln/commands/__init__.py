"""Subcommands of the ``topovln`` CLI other than ``run`` (see topovln/cli.py's COMMANDS)."""
