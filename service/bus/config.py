"""The bus's section of the configuration (`[bus]`): it lives with the bus, which the service's
configuration includes."""

from __future__ import annotations

from pydantic import Field

from service.config_base import Section


class BusConfig(Section):
    """`[bus]`: the Zenoh session. ``zenoh_config``: a json5 Zenoh config file (relative paths are
    taken from the config file's folder, and so are the file paths inside it: TLS keys and
    certificates, the user/password dictionary); ``listen`` / ``connect``: endpoints added on
    top of it; ``mode``: peer, client or router (unset: the file's, else peer). ``backend``:
    "zenoh", or "memory" for an in-process bus (one-process tests: every bus of the process
    meets on one in-memory network, no Zenoh)."""

    backend: str = Field(default="zenoh", pattern="^(zenoh|memory)$")
    zenoh_config: str | None = None
    mode: str | None = Field(default=None, pattern="^(peer|client|router)$")
    listen: list[str] = Field(default_factory=list)
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
