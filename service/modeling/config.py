"""Configuration of service/modeling (the `[modeling]` section)."""

from service.config_base import Section


class ModelingConfig(Section):
    """The `[modeling]` section. Units in every name."""
