"""The certificates of `cableplug bus certs`, checked with cryptography's own X.509 verification."""

from __future__ import annotations

import ipaddress
import stat

import pytest

x509 = pytest.importorskip("cryptography.x509", reason="the certificates need the extra 'secure'")

from cryptography.exceptions import InvalidSignature  # noqa: E402
from cryptography.x509.oid import NameOID  # noqa: E402

from service.bus.certs import make_certs  # noqa: E402


def load(path):
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_each_name_is_a_certificate_of_the_ca_with_its_cn(tmp_path) -> None:
    issued = make_certs(tmp_path, ["router", "operator"], router_sans=("robot.lan", "10.0.0.5"))
    ca = load(tmp_path / "ca.pem")
    for name, files in issued.items():
        cert = load(files.cert_path)
        cert.verify_directly_issued_by(ca)  # raises if not signed by the CA
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        assert stat.S_IMODE(files.key_path.stat().st_mode) == 0o600
    san = load(issued["router"].cert_path).extensions.get_extension_for_class(
        x509.SubjectAlternativeName
    )
    assert "robot.lan" in san.value.get_values_for_type(x509.DNSName)
    assert ipaddress.ip_address("10.0.0.5") in san.value.get_values_for_type(x509.IPAddress)
    # the CA is reused: a later identity belongs to the same deployment
    ca_bytes = (tmp_path / "ca.pem").read_bytes()
    later = make_certs(tmp_path, ["viewer"])["viewer"]
    assert (tmp_path / "ca.pem").read_bytes() == ca_bytes
    load(later.cert_path).verify_directly_issued_by(ca)
    # another folder is another CA: its certificates are not this one's
    other = make_certs(tmp_path / "other", ["operator"])["operator"]
    with pytest.raises((ValueError, InvalidSignature)):
        load(other.cert_path).verify_directly_issued_by(ca)


def test_a_name_that_is_not_a_file_name_is_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="identity name"):
        make_certs(tmp_path, ["../x"])
    assert not (tmp_path / "ca.pem").exists()
