"""Configuration of the simulator: the `[sim]` section (scenario, cable, sockets, cameras)."""

from service.config_base import Section


class SimConfig(Section):
    """`[sim]`."""

    seed: int = 0
