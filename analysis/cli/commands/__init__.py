"""Subcommands of the ``bsrvh`` CLI: each module has ``register(subparsers)``."""
