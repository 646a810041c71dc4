"""Who may do what on the bus: the roles (what each node, the operator, a viewer and the served
simulator put, subscribe to, serve and ask), the identities (a certificate's common name and a
user name; a process running several nodes holds one identity with their roles), and the
router's Zenoh ``access_control`` section built from them (default deny).

This table is the one place the permissions are written; ``deploy/secure/router.json5`` holds its
output (``cableplug bus acl``), and a test checks that they agree. Keys are relative to
``cableplug/{robot}/``; a key may hold ``*`` (one chunk) or end in ``**``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

PREFIX = "cableplug"


@dataclass(frozen=True)
class Role:
    """What one participant does on the bus (keys relative to ``cableplug/{robot}/``)."""

    puts: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()
    serves: tuple[str, ...] = ()  # queryables
    asks: tuple[str, ...] = ()  # queries
    tokens: tuple[str, ...] = ()  # liveliness tokens it declares
    watches_health: bool = True  # liveliness subscriber on health/*


#: Every service process follows arm/state (the end effector's poses by stamp) and watches
#: health/*; these come on top of each node's own keys.
_PROCESS = ("arm/state",)

ROLES: dict[str, Role] = {
    "control": Role(
        # sim/arm/command: the arm driver "bus" (a served arm) belongs to control
        puts=("arm/state", "control/twist", "control/status", "sim/arm/command"),
        subscribes=(*_PROCESS, "control/goal", "model/cable", "sim/arm/state"),
        tokens=("health/control",),
    ),
    "task": Role(
        puts=("control/goal", "task/status", "model/profile"),
        subscribes=(
            *_PROCESS,
            "control/status",
            "perception/socket",
            "perception/cable_cloud",
            "model/cable",
        ),
        serves=("task/run", "task/cancel"),
        tokens=("health/task",),
    ),
    "perception": Role(
        # camera/*/frame: its input frames with [record] camera_frames; camera/*/request: the
        # bus cameras' requests to a served camera (cameras belong to perception)
        puts=("perception/cable_cloud", "perception/socket", "camera/*/frame", "camera/*/request"),
        subscribes=(*_PROCESS, "camera/*/frame"),
        tokens=("health/perception",),
    ),
    "modeling": Role(
        puts=("model/cable",),
        subscribes=(*_PROCESS, "perception/cable_cloud", "model/profile"),
        tokens=("health/modeling",),
    ),
    # `cableplug sim serve`: the simulated arm and cameras, and the truth for tests and benches
    "sim": Role(
        puts=("sim/arm/state", "camera/*/frame"),
        subscribes=("sim/arm/command", "camera/*/request"),
        serves=("sim/truth",),
        tokens=("health/sim",),
    ),
    # the operator's console (`cableplug trigger|run|status`): starts and cancels tasks, sees all
    "operator": Role(subscribes=("**",), asks=("task/run", "task/cancel")),
    # a dashboard, a recorder on another host: sees everything, sends nothing
    "viewer": Role(subscribes=("**",)),
}

#: Identity (certificate CN = user name) -> its roles. The single nodes, the processes of
#: deploy/examples/split (control + task, perception + modelling, the simulator) and the whole
#: service in one process.
IDENTITIES: dict[str, tuple[str, ...]] = {
    "operator": ("operator",),
    "viewer": ("viewer",),
    "sim": ("sim",),
    "control": ("control",),
    "task": ("task",),
    "perception": ("perception",),
    "modeling": ("modeling",),
    "control-task": ("control", "task"),
    "perception-modeling": ("perception", "modeling"),
    "service": ("control", "task", "perception", "modeling"),
}


@dataclass
class _Rules:
    robot: str
    rules: list[dict] = field(default_factory=list)

    def add(self, rid: str, messages: list[str], flow: str, keys: tuple[str, ...]) -> str | None:
        if not keys:
            return None
        self.rules.append(
            {
                "id": rid,
                "messages": messages,
                "flows": [flow],
                "permission": "allow",
                "key_exprs": [f"{PREFIX}/{self.robot}/{k}" for k in keys],
            }
        )
        return rid


def _role_rules(out: _Rules, name: str, role: Role) -> list[str]:
    """The router's rules of one role: ingress = what the role's client sends to the router,
    egress = what the router forwards to it. A client publishes only where it knows of a
    subscriber and asks only where it knows of a queryable (Zenoh's interests), so a putter is
    told of the subscribers of its keys and an asker of the queryables of its."""
    ids = [
        out.add(f"{name}/put", ["put", "delete"], "ingress", role.puts),
        out.add(f"{name}/put-matching", ["declare_subscriber"], "egress", role.puts),
        out.add(f"{name}/subscribe", ["declare_subscriber"], "ingress", role.subscribes),
        out.add(f"{name}/receive", ["put", "delete"], "egress", role.subscribes),
        out.add(f"{name}/serve", ["declare_queryable", "reply"], "ingress", role.serves),
        out.add(f"{name}/served-query", ["query"], "egress", role.serves),
        out.add(f"{name}/ask", ["query"], "ingress", role.asks),
        out.add(f"{name}/ask-matching", ["declare_queryable"], "egress", role.asks),
        out.add(f"{name}/answer", ["reply"], "egress", role.asks),
        out.add(f"{name}/token", ["liveliness_token"], "ingress", role.tokens),
    ]
    if role.watches_health:
        ids.append(
            out.add(
                f"{name}/watch-health",
                ["declare_liveliness_subscriber", "liveliness_query"],
                "ingress",
                ("health/*",),
            )
        )
        ids.append(
            out.add(f"{name}/health", ["liveliness_token", "reply"], "egress", ("health/*",))
        )
    return [i for i in ids if i]


def access_control(
    robot: str = "*",
    roles: dict[str, Role] | None = None,
    identities: dict[str, tuple[str, ...]] | None = None,
) -> dict:
    """The router's ``access_control`` section: default deny, one subject per identity (its
    certificate's CN and its user name, both required), one policy per identity giving it the
    rules of its roles. ``robot``: the robot name of the key space (``*``: any)."""
    roles = ROLES if roles is None else roles
    identities = IDENTITIES if identities is None else identities
    out = _Rules(robot)
    by_role = {name: _role_rules(out, name, role) for name, role in roles.items()}
    subjects, policies = [], []
    for ident, its_roles in identities.items():
        unknown = [r for r in its_roles if r not in roles]
        if unknown:
            raise ValueError(f"identity {ident!r}: unknown roles {unknown}")
        subjects.append({"id": ident, "cert_common_names": [ident], "usernames": [ident]})
        rules = [rid for r in its_roles for rid in by_role[r]]
        policies.append({"id": ident, "rules": rules, "subjects": [ident]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": out.rules,
        "subjects": subjects,
        "policies": policies,
    }
