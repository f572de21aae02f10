"""The ``ptos`` command line: one module a subcommand, each with ``register(subparsers)``."""
