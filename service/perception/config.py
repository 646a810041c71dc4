"""Configuration of service/perception (the `[perception]` section)."""

from service.config_base import Section


class PerceptionConfig(Section):
    """The `[perception]` section. Units in every name."""
