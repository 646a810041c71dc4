"""The paper's experiments (`cableplug bench plug|grasp|align|disturb|report`) and the report.

Each module with ``register(subparsers)`` is ``cableplug bench <name>`` (see
``service.cli.main``). The report's figures need matplotlib: ``pip install cableplug[experiments]``.
"""
