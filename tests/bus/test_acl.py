"""The role table of the secured router against the code: every key a node publishes or
subscribes to is in its role (read from the nodes' sources), and the access control built from
the table is accepted by Zenoh as it is."""

from __future__ import annotations

import json
import re
from pathlib import Path

import zenoh

from service.bus.acl import IDENTITIES, ROLES, access_control

REPO = Path(__file__).resolve().parents[2]
NODES = {
    "control": ["service/control"],
    "task": ["service/task"],
    "perception": ["service/perception", "drivers/bus_camera.py"],
    "modeling": ["service/modeling"],
}
CALL = re.compile(r'\.(publisher|subscribe|latest)\(\s*f?"([^"]+)"')


def keys_in_code(paths: list[str]) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {"publisher": set(), "subscribe": set()}
    for p in paths:
        root = REPO / p
        for file in [root] if root.is_file() else root.rglob("*.py"):
            for kind, key in CALL.findall(file.read_text()):
                key = re.sub(r"\{[^}]*\}", "*", key)  # camera/{name}/frame -> camera/*/frame
                found["publisher" if kind == "publisher" else "subscribe"].add(key)
    return found


def covered(key: str, patterns: tuple[str, ...]) -> bool:
    return any(
        p == "**" or re.fullmatch(p.replace("*", "[^/]+"), key) is not None for p in patterns
    )


def test_every_key_a_node_uses_is_in_its_role() -> None:
    for node, paths in NODES.items():
        found = keys_in_code(paths)
        assert found["publisher"], f"{node}: no publisher found in {paths}"
        role = ROLES[node]
        for key in found["publisher"]:
            assert covered(key, role.puts), f"{node} publishes {key}, not in ROLES[{node!r}]"
        for key in found["subscribe"]:
            assert covered(key, role.subscribes), f"{node} subscribes {key}, not in its role"


def test_zenoh_accepts_the_access_control_and_every_identity_has_a_policy() -> None:
    acl = access_control("jaco")
    conf = zenoh.Config()
    conf.insert_json5("access_control", json.dumps(acl))  # Zenoh rejects unknown keys/values
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    rules = {r["id"] for r in acl["rules"]}
    for policy in acl["policies"]:
        assert set(policy["rules"]) <= rules
    assert {p["subjects"][0] for p in acl["policies"]} == set(IDENTITIES)
    assert all(k.startswith("cableplug/jaco/") for r in acl["rules"] for k in r["key_exprs"])
