"""One robot's side of the swarm's agreement on the bus (onboard perception): what it sends and
what it hears, around its `Consensus` (`hsi.swarm.consensus`). No I/O of its own: the agent
(`hsi.swarm.agent.run_agent`) hands it what comes and publishes what it gives.

- **Its own votes** go out in one `Gossip` on ``hsi/robot/<id>/vote`` per step that has any,
  and again every ``resend_s`` while a decision is open, and its sightings of the last
  `RECENT_S` while they are not yet evidence (a link that loses messages only delays the
  decision).
- **A simulated radio range** (``radio_range_m``): a robot hears only the gossip of robots
  that near (each gossip says where its sender is).
- **Relaying** (``relay``, on with a radio range): a robot passes on each new vote it heard,
  once, in its next gossip; and its resends carry every vote it holds for the open decision
  (not only its own): the votes cross a swarm that not everyone hears, and a vote lost on one
  hop comes again.
- **A robot behind** (its gossip says a lower height) is sent the certificates of the decisions
  it lacks, once per ``resend_s`` per height; a robot that starts late fetches them from
  ``hsi/robot/*/decisions`` (`Agreement.adopt`).
"""

from __future__ import annotations

import math
import random

from hsi.config import PerceptionConfig
from hsi.messages import Certificate, Gossip, Vote
from hsi.swarm.consensus import Consensus, Decided, Timeouts
from hsi.swarm.faults import LIAR, liar
from hsi.swarm.signing import Keyring

RECENT_S = 3.0
"""s: a robot sends its sightings again for this long while they are not yet evidence (a lost
sighting must not let the next gesture be decided before its own)."""
MAX_VOTES = 4096
"""Votes in one gossip at most (the rest wait for the next)."""


class Agreement:
    """Robot ``me`` of ``n`` in the agreement, on the bus's terms. ``fault``: the injected fault
    (`hsi.swarm.faults`: ``liar`` lies in every vote it sends; a ``stuck`` camera is the eyes'
    business and changes nothing here)."""

    def __init__(self, me: int, n: int, cfg: PerceptionConfig, *, fault: str = "", seed: int = 0) -> None:
        self.me, self.n, self.cfg = me, n, cfg
        timeouts = Timeouts(cfg.propose_timeout_s, cfg.vote_timeout_s, cfg.vote_timeout_s, cfg.per_round_s)
        lie = liar(random.Random(seed * 7919 + me), n) if fault == LIAR else None
        self.consensus = Consensus(me, n, Keyring(cfg.secret, n), timeouts=timeouts, repeat_gap_s=cfg.repeat_gap_s,
                                   evidence=cfg.evidence, lie=lie)
        self.fault = fault
        self.relays: list[Vote] = []  # votes heard, to pass on
        self.behind: dict[int, float] = {}  # height a neighbour lacks -> when its certificate was last sent
        self.owed: list[int] = []  # heights to send the certificate of
        self.next_resend = -math.inf

    # -- in ----------------------------------------------------------------------------------
    def observe(self, gesture: str, stamp: float, confidence: float, now: float) -> None:
        """Its own camera (its eyes' filter) saw ``gesture`` at ``stamp``."""
        self.consensus.observe(gesture, stamp, confidence, now)

    def hear(self, g: Gossip, now: float, at: tuple[float, float] | None) -> bool:
        """Another robot's gossip (``at``: where this robot is, if it knows); False when it came
        from out of radio range (and was ignored)."""
        r = self.cfg.radio_range_m
        if r is not None and at is not None and g.x is not None and g.y is not None and math.hypot(g.x - at[0], g.y - at[1]) > r:
            return False
        c = self.consensus
        relay = self.cfg.relays
        for v in g.votes:
            if c.receive(v, now) and relay:
                self.relays.append(v)
        if g.height < c.height and now - self.behind.get(g.height, -math.inf) >= self.cfg.resend_s:
            self.behind[g.height] = now
            self.owed.append(g.height)
        return True

    def adopt(self, certs: list[Certificate], now: float) -> int:
        """Decisions fetched from other robots (any order, repeats and junk included): the ones
        that extend this robot's sequence are taken, in order; how many."""
        by_height: dict[int, list[Certificate]] = {}
        for cert in certs:
            by_height.setdefault(cert.height, []).append(cert)
        taken = 0
        while self.consensus.height in by_height:
            if not any(self.consensus.adopt(cert, now) for cert in by_height.pop(self.consensus.height)):
                break
            taken += 1
        return taken

    def tick(self, now: float) -> None:
        self.consensus.tick(now)

    # -- out ---------------------------------------------------------------------------------
    def take_decided(self) -> list[Decided]:
        return self.consensus.take_decided()

    def gossip(self, now: float, at: tuple[float, float] | None) -> Gossip | None:
        """What to send now, or None: its new votes, the relays due, its own votes again (every
        ``resend_s`` while a decision is open), the certificates a robot behind lacks."""
        c = self.consensus
        votes = c.take_outbox()
        if self.relays:
            votes += self.relays
            self.relays = []
        recent = [o for o in c.obs.get(self.me, ()) if o.stamp > max(c.after, now - RECENT_S)]
        if (c.s.active or recent) and now >= self.next_resend:
            self.next_resend = now + self.cfg.resend_s
            again = c.open_votes() if self.cfg.relays else c.own_votes()
            if not c.s.active:  # only sightings, not yet evidence: the recent ones (an old misreading is let go)
                again = [v for v in again if v.kind != "obs" or v.stamp > now - RECENT_S]
            sent = {v.sig for v in votes}
            votes += [v for v in again if v.sig not in sent]
        while self.owed:
            cert = c.certificate(self.owed.pop())
            if cert is not None:
                votes += [cert.proposal, *cert.precommits]
        if not votes:
            return None
        return Gossip(robot=self.me, stamp=now, height=c.height, x=None if at is None else at[0],
                      y=None if at is None else at[1], votes=votes[:MAX_VOTES])

    def certificates(self) -> list[Certificate]:
        """Every decision's proof, in order (what ``hsi/robot/<id>/decisions`` serves)."""
        return [d.certificate for d in self.consensus.decided]
