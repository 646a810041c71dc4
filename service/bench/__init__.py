"""Benchmarks and experiments: each module with ``register(subparsers)`` is
``cableplug bench <name>`` (see ``service.cli.main``). Figures: medians and p99, printed as a
table, and with ``--json FILE`` the same figures as JSON."""
