"""Subcommands of ``harness``: one module per command, each with ``register(subparsers)``."""
