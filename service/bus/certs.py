"""Certificates for Zenoh's mutual TLS (``cableplug bus certs``): one certificate authority and,
per identity, a private key and a certificate signed by it whose common name is the identity's
name (what the router's access control matches, ``cert_common_names``). The router's certificate
also carries its host names and addresses as subject alternative names (what a client checks
with ``verify_name_on_connect``).

Built on the ``cryptography`` package (extra ``secure``). Keys are ECDSA P-256, written
unencrypted with mode 0600 (Zenoh reads them without a passphrase).
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

CA_NAME = "ca"
#: The router's default subject alternative names: loopback only (add the host's own names).
ROUTER_SANS = ("localhost", "127.0.0.1")


@dataclass(frozen=True)
class Issued:
    """The files of one identity: its key and its certificate (PEM)."""

    name: str
    key_path: Path
    cert_path: Path


def _crypto():
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
    except ImportError:
        raise RuntimeError(
            "certificates need the 'cryptography' package: pip install 'cableplug[secure]'"
        ) from None
    return x509, hashes, serialization, ec, ExtendedKeyUsageOID, NameOID


def _write_key(path: Path, key) -> None:
    _, _, serialization, _, _, _ = _crypto()
    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _write_cert(path: Path, cert) -> None:
    _, _, serialization, _, _, _ = _crypto()
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _san(names: tuple[str, ...]):
    x509 = _crypto()[0]
    entries = []
    for n in names:
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            entries.append(x509.DNSName(n))
    return x509.SubjectAlternativeName(entries)


def check_name(name: str) -> str:
    """An identity name: letters, digits, '-', '_', '.' (it becomes a file name and a CN)."""
    if not name or not all(c.isalnum() or c in "-_." for c in name) or name.startswith("."):
        raise ValueError(f"identity name {name!r}: use letters, digits, '-', '_' or '.'")
    return name


def make_ca(out: Path, days: int = 3650, name: str = "cableplug CA"):
    """A new CA in ``out`` (``ca.pem``, ``ca.key``); returns (key, certificate)."""
    x509, hashes, _, ec, _, NameOID = _crypto()
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    out.mkdir(parents=True, exist_ok=True)
    _write_key(out / f"{CA_NAME}.key", key)
    _write_cert(out / f"{CA_NAME}.pem", cert)
    return key, cert


def load_ca(out: Path):
    """The CA of ``out`` (``ca.pem``, ``ca.key``) as (key, certificate)."""
    x509, _, serialization, _, _, _ = _crypto()
    key = serialization.load_pem_private_key((out / f"{CA_NAME}.key").read_bytes(), None)
    cert = x509.load_pem_x509_certificate((out / f"{CA_NAME}.pem").read_bytes())
    return key, cert


def issue(out: Path, ca, name: str, sans: tuple[str, ...] = (), days: int = 825) -> Issued:
    """``{name}.key`` + ``{name}.pem`` in ``out``: CN = ``name``, signed by ``ca`` (key, cert),
    usable as TLS server and client; ``sans`` (host names, IP addresses) for a listener."""
    x509, hashes, _, ec, EKU, NameOID = _crypto()
    check_name(name)
    ca_key, ca_cert = ca
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    builder = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([EKU.SERVER_AUTH, EKU.CLIENT_AUTH]), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
            critical=False,
        )
    )
    # rustls (Zenoh's TLS) wants a SAN on every end-entity certificate; the name itself at least
    builder = builder.add_extension(_san(tuple(dict.fromkeys((*sans, name)))), critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())
    out.mkdir(parents=True, exist_ok=True)
    issued = Issued(name, out / f"{name}.key", out / f"{name}.pem")
    _write_key(issued.key_path, key)
    _write_cert(issued.cert_path, cert)
    return issued


def make_certs(
    out: Path, names: list[str], router: str = "router", router_sans: tuple[str, ...] = ROUTER_SANS
) -> dict[str, Issued]:
    """The CA of ``out`` (made when absent, reused when present) and a key + certificate per
    name; the name ``router`` gets ``router_sans``. Returns the issued files by name."""
    for n in names:
        check_name(n)
    ca = load_ca(out) if (out / f"{CA_NAME}.pem").is_file() else make_ca(out)
    return {
        n: issue(out, ca, n, sans=router_sans if n == router else ()) for n in dict.fromkeys(names)
    }
