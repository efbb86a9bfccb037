"""A testbed's keys: one certificate authority, one key and certificate per role.

The role is the certificate's common name; the hub's access control (`hsi.security.acl`) grants
by it. A testbed folder made by ``hsi keys init DIR`` holds, all PEM::

    ca.crt                  the authority's certificate (public: every process needs it)
    ca.key                  the authority's private key (only ``hsi keys add`` needs it: keep it here)
    <role>.crt, <role>.key  one pair per role: hub, operator, world, tracker, console, status, robot-<id>

Copy each machine only what it needs: a Raspberry Pi on robot 3 gets ``ca.crt``,
``robot-3.crt`` and ``robot-3.key``. Keys are EC P-256 in PKCS#8 (what rustls, under zenoh's
TLS, reads); every private key is created with mode 0600 and never printed. The hub's
certificate names the addresses it is reached at (subject alternative names: ``IP:127.0.0.1``
and any ``--hub-address``), which a client checks when it connects.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from hsi.config import ConfigError

CA = "ca"
FIXED_ROLES = ("hub", "operator", "world", "tracker", "console", "status")
"""Every role but the robots'; a robot's role is ``robot-<id>``."""
_ROBOT = re.compile(r"robot-(0|[1-9][0-9]{0,5})")


class KeyFileError(ConfigError):
    """A testbed folder or role that cannot be used (one-line message)."""


def check_role(role: str) -> str:
    """``role`` when it is one of `FIXED_ROLES` or ``robot-<id>``; else `KeyFileError`."""
    if role in FIXED_ROLES or _ROBOT.fullmatch(role):
        return role
    raise KeyFileError(f"unknown role {role!r}; use one of {', '.join(FIXED_ROLES)} or robot-<id> (e.g. robot-7)")


def robot_role(robot: int) -> str:
    return f"robot-{int(robot)}"


def robot_of_role(role: str) -> int | None:
    """The robot id of ``robot-<id>``, None for any other role."""
    m = _ROBOT.fullmatch(role)
    return int(m.group(1)) if m else None


@dataclass(frozen=True)
class RoleFiles:
    """Where one role's material lies in a testbed folder."""

    ca: Path
    cert: Path
    key: Path


def files(folder: str | Path, role: str) -> RoleFiles:
    folder = Path(folder)
    return RoleFiles(ca=folder / f"{CA}.crt", cert=folder / f"{role}.crt", key=folder / f"{role}.key")


# -- writing -----------------------------------------------------------------------------
def _write_private(path: Path, key: ec.EllipticCurvePrivateKey, *, replace: bool) -> None:
    """PKCS#8 PEM, created 0600 (never readable by others, not even for a moment)."""
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    if replace and path.exists():
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    os.chmod(path, 0o600)  # O_CREAT's mode is masked by the umask, which can only remove bits; be explicit


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    os.chmod(path, 0o644)


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "hsi testbed"), x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _hub_names(addresses: list[str]) -> list[x509.GeneralName]:
    names: list[x509.GeneralName] = []
    for a in ["127.0.0.1", *addresses]:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(a)))
        except ValueError:
            if not re.fullmatch(r"[A-Za-z0-9]([A-Za-z0-9.-]{0,251}[A-Za-z0-9])?", a):
                raise KeyFileError(f"--hub-address {a!r} is neither an IP address nor a DNS name") from None
            names.append(x509.DNSName(a))
    return list(dict.fromkeys(names))  # 127.0.0.1 given twice is named once


def init(folder: str | Path, *, robots: int = 3, hub_addresses: list[str] | None = None, days: int = 730,
         force: bool = False) -> list[str]:
    """A new authority and every role's key in ``folder`` (created 0700); returns the roles.

    Refuses a folder that already holds an authority unless ``force`` (which replaces every key:
    each machine then needs its new files)."""
    folder = Path(folder)
    if robots < 0 or robots > 10000:
        raise KeyFileError("--robots must be in 0..10000")
    if (folder / f"{CA}.key").exists() and not force:
        raise KeyFileError(f"{folder} already holds a testbed authority; --force replaces it and every key")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.chmod(folder, 0o700)
    except OSError as e:
        raise KeyFileError(f"cannot make the key folder {folder}: {e.strerror or e}") from None
    now = dt.datetime.now(dt.timezone.utc)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = (
        x509.CertificateBuilder()
        .subject_name(_name("hsi testbed CA")).issuer_name(_name("hsi testbed CA"))
        .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=3650))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, key_cert_sign=True, crl_sign=True,
                                     encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    _write_private(folder / f"{CA}.key", ca_key, replace=True)
    _write_cert(folder / f"{CA}.crt", ca_cert)
    for stale in [*folder.glob("robot-*.crt"), *folder.glob("robot-*.key")]:
        stale.unlink()  # robots of the old authority would no longer connect anyway
    roles = [*FIXED_ROLES, *(robot_role(i) for i in range(robots))]
    for role in roles:
        add(folder, role, hub_addresses=hub_addresses, days=days, replace=True)
    return roles


def add(folder: str | Path, role: str, *, hub_addresses: list[str] | None = None, days: int = 730,
        replace: bool = False) -> RoleFiles:
    """A new key and certificate for ``role``, signed by the folder's authority.

    An existing role is refused unless ``replace`` (a routine rotation: the old certificate stays
    valid until it expires, see `docs/security.md`)."""
    check_role(role)
    if not 1 <= days <= 36500:
        raise KeyFileError("--days must be in 1..36500")
    f = files(folder, role)
    ca_key, ca_cert = _load_authority(Path(folder))
    if f.key.exists() and not replace:
        raise KeyFileError(f"{f.key} exists; --replace makes a new key for {role}")
    now = dt.datetime.now(dt.timezone.utc)
    key = ec.generate_private_key(ec.SECP256R1())
    usage = [ExtendedKeyUsageOID.CLIENT_AUTH] + ([ExtendedKeyUsageOID.SERVER_AUTH] if role == "hub" else [])
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(role)).issuer_name(ca_cert.subject)
        .public_key(key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                     crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usage), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    names = _hub_names(hub_addresses or []) if role == "hub" else [x509.DNSName(role)]
    builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())
    _write_private(f.key, key, replace=replace)
    _write_cert(f.cert, cert)
    return f


def _load_authority(folder: Path) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    kf, cf = folder / f"{CA}.key", folder / f"{CA}.crt"
    if not kf.exists() or not cf.exists():
        raise KeyFileError(f"{folder} holds no testbed authority ({CA}.key and {CA}.crt); make one with: hsi keys init {folder}")
    try:
        key = serialization.load_pem_private_key(kf.read_bytes(), password=None)
        cert = x509.load_pem_x509_certificate(cf.read_bytes())
    except (ValueError, TypeError) as e:
        raise KeyFileError(f"{folder}: unreadable authority: {str(e).splitlines()[0]}") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise KeyFileError(f"{kf}: not an EC key")
    return key, cert


# -- reading and checking ----------------------------------------------------------------
def load_cert(path: Path) -> x509.Certificate:
    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except FileNotFoundError:
        raise KeyFileError(f"no certificate {path}") from None
    except (ValueError, OSError) as e:
        raise KeyFileError(f"{path}: not a PEM certificate ({str(e).splitlines()[0]})") from None


def common_name(cert: x509.Certificate) -> str:
    cns = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(cns[0].value) if cns else ""


def signed_by(cert: x509.Certificate, ca: x509.Certificate) -> bool:
    try:
        cert.verify_directly_issued_by(ca)
        return True
    except (ValueError, TypeError, InvalidSignature):
        return False


def check(folder: str | Path, role: str) -> RoleFiles:
    """The files of ``role`` in ``folder``, checked before any connection: present, the key
    private to its owner (mode 0600, as ssh insists), the certificate this role's, signed by the
    folder's authority, within its validity, and matching the key. One-line `KeyFileError` otherwise."""
    check_role(role)
    folder = Path(folder)
    if not folder.is_dir():
        raise KeyFileError(f"--secure {folder}: not a folder (make one with: hsi keys init {folder})")
    f = files(folder, role)
    ca = load_cert(f.ca)
    cert = load_cert(f.cert)
    if not f.key.exists():
        raise KeyFileError(f"no private key {f.key} for role {role}")
    mode = stat.S_IMODE(f.key.stat().st_mode)
    if mode & 0o077:
        raise KeyFileError(f"{f.key} is readable by others (mode {mode:04o}); chmod 600 {f.key}")
    if common_name(cert) != role:
        raise KeyFileError(f"{f.cert} is the certificate of {common_name(cert)!r}, not of {role!r}")
    if not signed_by(cert, ca):
        raise KeyFileError(f"{f.cert} is not signed by the authority in {f.ca}")
    now = dt.datetime.now(dt.timezone.utc)
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        raise KeyFileError(f"{f.cert} is not valid now (valid {cert.not_valid_before_utc:%Y-%m-%d} to "
                        f"{cert.not_valid_after_utc:%Y-%m-%d}); make a new one with: hsi keys add {folder} {role} --replace")
    try:
        key = serialization.load_pem_private_key(f.key.read_bytes(), password=None)
    except (ValueError, TypeError) as e:
        raise KeyFileError(f"{f.key}: not a PEM private key ({str(e).splitlines()[0]})") from None
    if key.public_key().public_numbers() != cert.public_key().public_numbers():
        raise KeyFileError(f"{f.key} does not belong to {f.cert}")
    return f


def robots_in(folder: str | Path) -> list[int]:
    """The robot ids whose certificates lie in ``folder`` and are signed by its authority: the
    robots the hub admits (a robot is added with ``hsi keys add``, then the hub restarted)."""
    folder = Path(folder)
    ca = load_cert(folder / f"{CA}.crt")
    ids = []
    for path in sorted(folder.glob("robot-*.crt")):
        robot = robot_of_role(path.stem)
        if robot is None:
            continue
        cert = load_cert(path)
        if common_name(cert) == path.stem and signed_by(cert, ca):
            ids.append(robot)
    return sorted(ids)
