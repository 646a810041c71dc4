"""`cableplug bus ...`: the secured bus (``deploy/secure/``).

- ``cableplug bus certs --out DIR [--host NAME]... [--configs DIR] NAME...``: a CA in DIR (made
  once, reused after) and a key + certificate per NAME (CN = NAME; the name ``router`` also gets
  the ``--host`` names and addresses as SANs), and a drawn password per NAME other than the
  router in DIR/users.txt (the router's dictionary); with ``--configs`` the passwords are also
  written into ``{configs}/{NAME}.json5``.
- ``cableplug bus acl --out DIR [--robot NAME]``: writes the router's and every identity's
  Zenoh config (the permissions of ``service/bus/acl.py``).
- ``cableplug bus router --zenoh-config FILE [--listen ENDPOINT]``: a Zenoh router in this
  process (relative paths in FILE from its folder) until SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from service.bus.certs import ROUTER_SANS, make_certs
from service.bus.secure_files import ROUTER, draw_passwords, write_deploy_files


def _certs(args: argparse.Namespace) -> int:
    out = Path(args.out)
    sans = tuple(args.host) if args.host else ROUTER_SANS
    try:
        issued = make_certs(out, list(args.names), router=ROUTER, router_sans=sans)
    except (ValueError, RuntimeError) as e:
        print(f"cableplug bus certs: {e}", file=sys.stderr)
        return 2
    users = [n for n in issued if n != ROUTER]
    draw_passwords(out, users, Path(args.configs) if args.configs else None)
    for item in issued.values():
        print(f"{item.name}: {item.key_path} {item.cert_path}")
    print(f"CA: {out / 'ca.pem'} (keep {out / 'ca.key'} off the robot)")
    if users:
        print(f"passwords: {out / 'users.txt'}")
    return 0


def _acl(args: argparse.Namespace) -> int:
    for path in write_deploy_files(Path(args.out), robot=args.robot):
        print(path)
    return 0


def _router(args: argparse.Namespace) -> int:
    import zenoh

    from service.bus.config import BusConfig
    from service.bus.errors import BusConfigError
    from service.bus.zenoh_config import zenoh_config

    cfg = BusConfig(zenoh_config=args.zenoh_config, mode="router", listen=args.listen or [])
    try:
        session = zenoh.open(zenoh_config(cfg))
    except (BusConfigError, zenoh.ZError) as e:
        print(f"cableplug bus router: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    print(f"router {session.zid()} up", flush=True)
    stop.wait()
    session.close()
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    bus = subparsers.add_parser("bus", help="the secured bus: certificates, ACL, router")
    commands = bus.add_subparsers(dest="bus_command", metavar="SUBCOMMAND", required=True)
    p = commands.add_parser("certs", help="a CA and a key + certificate per identity")
    p.add_argument("--out", required=True, metavar="DIR", help="folder of the CA, keys, certs")
    p.add_argument(
        "--host",
        action="append",
        metavar="NAME",
        help="a host name or address of the router (repeatable; default: localhost 127.0.0.1)",
    )
    p.add_argument("--configs", metavar="DIR", help="write the drawn passwords into DIR/NAME.json5")
    p.add_argument("names", nargs="+", metavar="NAME", help="identities (router, operator, ...)")
    p.set_defaults(func=_certs)
    p = commands.add_parser("acl", help="write the router's and the identities' Zenoh configs")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--robot", default="*", help="robot name of the key space (default: any)")
    p.set_defaults(func=_acl)
    p = commands.add_parser("router", help="run a Zenoh router from a config file")
    p.add_argument("--zenoh-config", required=True, metavar="FILE")
    p.add_argument("--listen", action="append", metavar="ENDPOINT", help="replaces the file's")
    p.set_defaults(func=_router)
