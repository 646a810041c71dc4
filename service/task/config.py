"""Configuration of service/task (the `[task]` section)."""

from service.config_base import Section


class TaskConfig(Section):
    """The `[task]` section. Units in every name."""
