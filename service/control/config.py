"""Configuration of service/control (the `[control]` section)."""

from service.config_base import Section


class ControlConfig(Section):
    """The `[control]` section. Units in every name."""
