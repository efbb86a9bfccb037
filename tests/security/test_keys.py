"""``hsi keys``: the files it writes, checked with openssl (an independent implementation),
their modes, what it prints (never a key), and the checks a process runs before it connects."""

import os
import shutil
import stat
import subprocess

import pytest

from hsi.security import keys
from tests.processes import hsi

ROLES = ["hub", "operator", "world", "tracker", "console", "status", "robot-0", "robot-1", "robot-2"]
needs_openssl = pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is not installed")


@pytest.fixture(scope="module")
def testbed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("keys") / "testbed"
    p = hsi("keys", "init", str(folder), "--robots", "3", "--hub-address", "192.168.1.10", "--hub-address", "hub.lab")
    assert p.returncode == 0, p.stderr
    return folder, p


def openssl(*args) -> str:
    return subprocess.run(["openssl", *args], capture_output=True, text=True, timeout=30, check=True).stdout


def test_init_writes_one_pair_per_role_private_keys_0600(testbed):
    folder, _ = testbed
    assert sorted(p.name for p in folder.iterdir()) == sorted(["ca.crt", "ca.key", *(f"{r}.crt" for r in ROLES), *(f"{r}.key" for r in ROLES)])
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    for role in ["ca", *ROLES]:
        assert stat.S_IMODE((folder / f"{role}.key").stat().st_mode) == 0o600, role
        assert (folder / f"{role}.key").read_text().startswith("-----BEGIN PRIVATE KEY-----")  # PKCS#8, unencrypted


def test_nothing_printed_holds_a_key(testbed):
    folder, p = testbed
    printed = p.stdout + p.stderr
    assert "PRIVATE KEY" not in printed and "BEGIN" not in printed
    for role in ["ca", *ROLES]:
        body = "".join((folder / f"{role}.key").read_text().splitlines()[1:-1])
        assert body[:40] not in printed
    listed = hsi("keys", "list", str(folder))
    assert listed.returncode == 0 and "PRIVATE" not in listed.stdout + listed.stderr


@needs_openssl
def test_openssl_verifies_every_role_against_the_authority_and_reads_its_common_name(testbed):
    folder, _ = testbed
    for role in ROLES:
        assert openssl("verify", "-CAfile", str(folder / "ca.crt"), str(folder / f"{role}.crt")).strip().endswith("OK")
        subject = openssl("x509", "-in", str(folder / f"{role}.crt"), "-noout", "-subject")
        assert f"CN = {role}" in subject or f"CN={role}" in subject
        key = openssl("pkey", "-in", str(folder / f"{role}.key"), "-noout", "-text")
        assert "prime256v1" in key or "P-256" in key


@needs_openssl
def test_the_hub_certificate_names_its_addresses(testbed):
    folder, _ = testbed
    san = openssl("x509", "-in", str(folder / "hub.crt"), "-noout", "-ext", "subjectAltName")
    assert "IP Address:127.0.0.1" in san and "IP Address:192.168.1.10" in san and "DNS:hub.lab" in san


@needs_openssl
def test_add_signs_a_late_robot_with_the_same_authority_and_replace_rotates_it(tmp_path):
    folder = tmp_path / "t"
    assert hsi("keys", "init", str(folder), "--robots", "1").returncode == 0
    assert hsi("keys", "add", str(folder), "robot-7").returncode == 0
    assert openssl("verify", "-CAfile", str(folder / "ca.crt"), str(folder / "robot-7.crt")).strip().endswith("OK")
    assert keys.robots_in(folder) == [0, 7]
    again = hsi("keys", "add", str(folder), "robot-7")
    assert again.returncode == 2 and len(again.stderr.strip().splitlines()) == 1 and "--replace" in again.stderr
    before = (folder / "robot-7.key").read_bytes()
    assert hsi("keys", "add", str(folder), "robot-7", "--replace").returncode == 0
    assert (folder / "robot-7.key").read_bytes() != before
    assert stat.S_IMODE((folder / "robot-7.key").stat().st_mode) == 0o600


@pytest.mark.parametrize("args, message", [
    (["add", "{d}", "robot-x"], "unknown role 'robot-x'"),
    (["add", "{d}/nowhere", "robot-1"], "holds no testbed authority"),
    (["init", "{d}"], "already holds a testbed authority"),
    (["init", "{d}/new", "--hub-address", "not an address!"], "neither an IP address nor a DNS name"),
])
def test_bad_key_commands_are_one_line_errors(tmp_path, args, message):
    assert hsi("keys", "init", str(tmp_path), "--robots", "0").returncode == 0
    p = hsi("keys", *[a.format(d=tmp_path) for a in args])
    assert p.returncode == 2 and message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


def test_check_refuses_what_would_not_connect_or_would_leak(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    keys.init(a, robots=2)
    keys.init(b, robots=2)
    assert keys.check(a, "robot-1").cert == a / "robot-1.crt"
    with pytest.raises(keys.KeyFileError, match="no certificate"):
        keys.check(tmp_path / "a", "robot-5")
    os.chmod(a / "robot-0.key", 0o644)
    with pytest.raises(keys.KeyFileError, match="readable by others"):
        keys.check(a, "robot-0")
    shutil.copy(b / "robot-1.crt", a / "robot-1.crt")  # another authority's certificate
    with pytest.raises(keys.KeyFileError, match="not signed by the authority"):
        keys.check(a, "robot-1")
    shutil.copy(a / "world.crt", a / "tracker.crt")  # somebody else's certificate
    with pytest.raises(keys.KeyFileError, match="certificate of 'world'"):
        keys.check(a, "tracker")
    shutil.copy(b / "operator.key", a / "operator.key")  # a key that is not the certificate's
    os.chmod(a / "operator.key", 0o600)
    with pytest.raises(keys.KeyFileError, match="does not belong"):
        keys.check(a, "operator")
    assert keys.robots_in(a) == [0]  # robot-1's certificate is now another authority's: not admitted
