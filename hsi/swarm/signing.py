"""Who said what: each robot signs its agreement votes (`hsi.messages.Vote`) with Ed25519, so a
vote relayed by another robot cannot be altered or forged on the way (`hsi.swarm.consensus`).

Keys are derived from a swarm secret and the robot's id (``sha256("hsi/<secret>/<id>")`` is
the private key's seed): every robot can check every other's votes with no key exchange. That
defends against what the agreement is built for, robots whose camera is broken or that lie about
what they saw, and against a relay that edits a vote; it does not defend against someone who
knows the secret and signs as another robot (in the secure profile the hub's access control
still lets each robot publish only on its own keys). Verifying is cached process-wide, so N
simulated robots in one process check each signature once.

    ring = Keyring("hsi", robots=10)
    vote = ring.sign(Vote(kind="obs", robot=3, stamp=1.2, gesture="Fist"))
    ring.verify(vote)          # True; False for a forged or altered vote, or an unknown robot
"""

from __future__ import annotations

import base64
import hashlib
from functools import lru_cache

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from hsi.messages import Vote


def body(vote: Vote) -> bytes:
    """What is signed: the vote's JSON without its signature (the model's field order: stable)."""
    return vote.model_dump_json(exclude={"sig"}).encode()


@lru_cache(maxsize=1 << 16)
def _check(public: bytes, data: bytes, sig: str) -> bool:
    try:
        Ed25519PublicKey.from_public_bytes(public).verify(base64.b64decode(sig, validate=True), data)
        return True
    except (InvalidSignature, ValueError):
        return False


class Keyring:
    """The signing keys of robots ``0..robots-1`` of one swarm (``secret`` names the swarm)."""

    def __init__(self, secret: str, robots: int) -> None:
        self.secret, self.robots = secret, robots
        self._private: dict[int, Ed25519PrivateKey] = {}
        self._public: dict[int, bytes] = {}

    def _key(self, robot: int) -> Ed25519PrivateKey:
        if robot not in self._private:
            seed = hashlib.sha256(f"hsi/{self.secret}/{robot}".encode()).digest()
            self._private[robot] = Ed25519PrivateKey.from_private_bytes(seed)
        return self._private[robot]

    def public(self, robot: int) -> bytes:
        if robot not in self._public:
            from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

            self._public[robot] = self._key(robot).public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
        return self._public[robot]

    def sign(self, vote: Vote) -> Vote:
        """``vote`` signed by its robot."""
        sig = base64.b64encode(self._key(vote.robot).sign(body(vote))).decode()
        return vote.model_copy(update={"sig": sig})

    def verify(self, vote: Vote) -> bool:
        """Whether ``vote`` carries its robot's signature over exactly what it says (and its
        robot belongs to the swarm)."""
        if not 0 <= vote.robot < self.robots or not vote.sig:
            return False
        return _check(self.public(vote.robot), body(vote), vote.sig)
