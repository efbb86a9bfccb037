"""The swarm's agreement on what the operator showed (onboard perception): every robot sees the
hand for itself, and the robots agree on one command sequence, in one order, by Byzantine
fault-tolerant consensus. Pure: no bus, no clock of its own (`hsi.swarm.onboard` is its driver).

**What is agreed.** Decision ``h`` (0, 1, 2, ...) is the ``h``-th command of the sequence: a
gesture, with its *evidence*, the signed sightings (`obs` votes) of more than a third of the
robots (`weak`) that their own camera saw that gesture after the previous decision. With fewer
than a third of the robots faulty, at least one robot that did not lie saw it: faulty robots
alone can never put a gesture into the sequence.

**How.** Each decision is one instance of Tendermint's algorithm (Buchman, Kwon, Milosevic, *The
latest gossip on BFT consensus*, 2018, Algorithm 1), rounds of propose, prevote, precommit: the
proposer of round ``r`` (robot ``(h + r) mod N``) proposes the gesture the most robots saw
first; a robot prevotes it when the evidence holds (`valid`) and it is not locked on another;
more than two thirds of prevotes (`quorum`) lock it and make robots precommit; more than two
thirds of precommits decide it. A proposer that is silent, lies or proposes what nobody saw
costs a round (a timeout); a robot that has seen nothing follows: it needs no sighting of its
own to vote on evidence. A height starts only when a robot holds evidence for it or hears a
vote for it, so a swarm that sees nothing sends nothing.

**Guarantees** (Tendermint's, for ``f < N/3`` faulty robots of ``N``):

- agreement: no two robots that follow the protocol decide differently at any height, whatever
  the faulty robots send, however late or lost any message is (quorums of more than two thirds
  intersect in a robot that follows the protocol, which never votes twice in one round);
- the sequence's order is its heights': every robot applies decision ``h`` after ``h - 1``;
- validity: every decided gesture was seen by at least one robot that follows the protocol;
- termination: once messages arrive within a bound (after any period of loss) and the robots'
  timeouts exceed it, every height that has evidence is decided; lost messages only delay.

**Where they end.** They hold for robots that run this protocol honestly with broken cameras
(a camera that always says Fist is outvoted: it cannot make evidence alone) and for up to
``f`` robots that lie in any way. With ``f`` or more faulty robots, or more than ``f`` robots
whose cameras misread the same gesture the same way, a wrong gesture can be decided, but still
the same one for everyone while fewer than a third lie. A faulty proposer can set the cut-off
after which sightings count for the next decision as late as its proposal; a gesture shown in
that instant is lost. Consecutive equal decisions need sightings `repeat_gap_s` apart (one
sighting of one hand is not two commands). Signatures are the swarm's (`hsi.swarm.signing`).

    c = Consensus(me=3, n=10, keyring=ring)
    c.observe("Fist", stamp=1.2, confidence=0.9, now=1.2)  # its own camera saw Fist
    c.receive(vote, now)                                    # a vote from the gossip
    c.tick(now)                                             # timeouts
    c.take_outbox()                                         # votes to send, signed
    c.take_decided()                                        # decisions made, in order
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from hsi.messages import Certificate, Vote
from hsi.swarm.signing import Keyring

PROPOSE, PREVOTE, PRECOMMIT = 0, 1, 2
MAX_AHEAD = 16
"""Heights beyond the current one whose votes are kept until it is decided (a robot behind)."""


def quorum(n: int) -> int:
    """Votes that are more than two thirds of ``n`` robots."""
    return 2 * n // 3 + 1


def weak(n: int) -> int:
    """Votes that are more than a third of ``n`` robots: one of them at least follows the protocol
    while fewer than ``n / 3`` do not."""
    return n // 3 + 1


def faults_tolerated(n: int) -> int:
    """The most faulty robots ``n`` robots tolerate: ``f`` with ``3 f < n``."""
    return (n - 1) // 3


def value_id(gesture: str, evidence: list[Vote]) -> str:
    """A proposed value's id: its gesture and the signatures of its evidence."""
    h = hashlib.sha256(gesture.encode())
    for e in sorted(evidence, key=lambda e: (e.robot, e.stamp, e.sig)):
        h.update(e.sig.encode())
    return h.hexdigest()[:16]


def digest(sequence: list[str]) -> str:
    """A command sequence's digest (``RobotState.sequence``): equal digests, equal sequences."""
    return hashlib.sha256(",".join(sequence).encode()).hexdigest()[:12] if sequence else ""


@dataclass(frozen=True)
class Timeouts:
    """Seconds each step waits in round 0, and how much longer in each later round."""

    propose_s: float = 0.3
    prevote_s: float = 0.2
    precommit_s: float = 0.2
    per_round_s: float = 0.1


@dataclass(frozen=True)
class Decided:
    """A decision: the ``height``-th command, its gesture, when it was last seen in its evidence
    (``seen``), the round that decided it, who saw it, and its proof."""

    height: int
    gesture: str
    seen: float
    round: int
    voters: tuple[int, ...]
    certificate: Certificate


@dataclass
class _Height:
    """One height's state (Tendermint's per-height variables and the votes heard)."""

    round: int = 0
    step: int = PROPOSE
    active: bool = False
    locked_value: str | None = None
    locked_round: int = -1
    valid_value: Vote | None = None
    valid_round: int = -1
    proposals: dict[int, Vote] = field(default_factory=dict)
    prevotes: dict[int, dict[int, Vote]] = field(default_factory=dict)
    precommits: dict[int, dict[int, Vote]] = field(default_factory=dict)
    timers: dict[tuple[int, int], float] = field(default_factory=dict)  # (step, round) -> deadline
    once: set[tuple[str, int]] = field(default_factory=set)  # rules that fire once per round
    proposed: set[int] = field(default_factory=set)


class Consensus:
    """One robot's side of the agreement over ``n`` robots (ids ``0..n-1``); ``me`` is its id.

    ``lie``, for fault injection only: what this robot sends instead of each vote it means
    (a Byzantine robot: `liar`); its own state follows the protocol."""

    def __init__(self, me: int, n: int, keyring: Keyring, *, timeouts: Timeouts = Timeouts(), repeat_gap_s: float = 1.0,
                 future_s: float = 0.5, keep_obs: int = 8, evidence: int | None = None,
                 lie: Callable[[Vote], list[Vote]] | None = None) -> None:
        if not 0 <= me < n:
            raise ValueError(f"robot {me} is not one of {n}")
        self.me, self.n, self.ring = me, n, keyring
        self.t, self.repeat_gap_s, self.future_s, self.keep_obs = timeouts, repeat_gap_s, future_s, keep_obs
        self.lie = lie
        self.evidence = weak(n) if evidence is None else min(evidence, n)  # sightings a decision needs (every robot the same)
        self.height = 0
        self.after, self.last_gesture = -math.inf, None  # the previous decision's cut-off and gesture
        self.decided: list[Decided] = []
        self.obs: dict[int, list[Vote]] = {}  # robot -> its newest sightings, oldest first
        self.seen: set[str] = set()  # signatures of every vote taken (relays of one vote are one)
        self.ahead: dict[int, list[Vote]] = {}  # votes of later heights
        self.invalid = 0  # votes refused: bad signature, not from the round's proposer, a height too far
        self._outbox: list[Vote] = []
        self._new: list[Decided] = []
        self._valid: dict[str, bool] = {}  # value id -> valid (at this height)
        self._candidate: Vote | None = None
        self._stale_candidate = True  # sightings or the height changed since it was found
        self.s = _Height()

    # -- inputs ------------------------------------------------------------------------------
    def observe(self, gesture: str, stamp: float, confidence: float, now: float) -> None:
        """This robot's own camera saw ``gesture`` at ``stamp`` (s): signed and sent."""
        if gesture == "None":
            return
        self._send(Vote(kind="obs", robot=self.me, stamp=stamp, gesture=gesture, confidence=confidence))
        self._advance(now)

    def receive(self, vote: Vote, now: float) -> bool:
        """A vote from the gossip: True when it is new and well signed (worth relaying)."""
        if vote.sig in self.seen:
            return False
        if not self.ring.verify(vote):
            self.invalid += 1
            return False
        self.seen.add(vote.sig)
        if not self._take(vote, now):
            return False
        self._advance(now)
        return True

    def adopt(self, cert: Certificate, now: float) -> bool:
        """A decision fetched from another robot (``hsi/robot/<id>/decisions``): its proposal and
        precommits, taken as votes; True when it decided this robot's current height."""
        if cert.height != self.height:
            return False
        before = self.height
        for vote in (cert.proposal, *cert.precommits):
            self.receive(vote, now)
        return self.height > before

    def tick(self, now: float) -> None:
        """Time passing: the timeouts due fire."""
        s = self.s
        for (step, rnd), deadline in sorted(s.timers.items(), key=lambda kv: kv[1]):
            if deadline <= now and s is self.s:
                del s.timers[(step, rnd)]
                self._timeout(step, rnd, now)
        self._advance(now)

    # -- outputs -----------------------------------------------------------------------------
    def take_outbox(self) -> list[Vote]:
        out, self._outbox = self._outbox, []
        return out

    def take_decided(self) -> list[Decided]:
        out, self._new = self._new, []
        return out

    def certificate(self, height: int) -> Certificate | None:
        return self.decided[height].certificate if 0 <= height < len(self.decided) else None

    def own_votes(self) -> list[Vote]:
        """What this robot has said at the current height, and its sightings since the last
        decision: sent again now and then, for links that lose messages."""
        s, me = self.s, self.me
        votes = [o for o in self.obs.get(me, ()) if o.stamp > self.after]
        votes += [p for r, p in s.proposals.items() if p.robot == me]
        votes += [v for table in (s.prevotes, s.precommits) for by in table.values() for v in by.values() if v.robot == me]
        return votes

    def open_votes(self) -> list[Vote]:
        """Every vote this robot holds for the current height, and every sighting since the last
        decision: what a relaying robot sends again (a hop that lost one gets it again)."""
        s = self.s
        votes = [o for sightings in self.obs.values() for o in sightings if o.stamp > self.after]
        votes += list(s.proposals.values())
        votes += [v for table in (s.prevotes, s.precommits) for by in table.values() for v in by.values()]
        return votes

    @property
    def round(self) -> int:
        return self.s.round

    # -- the rules ---------------------------------------------------------------------------
    def proposer(self, height: int, rnd: int) -> int:
        return (height + rnd) % self.n

    def _threshold(self, gesture: str) -> float:
        """Sightings of ``gesture`` count for the current height only when later than this."""
        return self.after + (self.repeat_gap_s if gesture == self.last_gesture else 0.0)

    def _take(self, vote: Vote, now: float) -> bool:
        if vote.kind == "obs":
            if vote.gesture in (None, "None") or vote.stamp > now + self.future_s:
                self.invalid += 1
                return False
            self._stale_candidate = True
            mine = self.obs.setdefault(vote.robot, [])
            mine.append(vote)
            mine.sort(key=lambda o: o.stamp)
            del mine[:-self.keep_obs]
            return True
        if vote.height < self.height:
            return False  # decided already: nothing to do with it (not relayed)
        if vote.height > self.height:
            if vote.height > self.height + MAX_AHEAD:
                self.invalid += 1
                return False
            self.ahead.setdefault(vote.height, []).append(vote)
            return True
        s = self.s
        if vote.kind == "proposal":
            if vote.robot != self.proposer(vote.height, vote.round):
                self.invalid += 1
                return False
            if vote.round in s.proposals:
                return False  # an equivocating proposer: its first proposal stands
            s.proposals[vote.round] = vote
            for e in vote.evidence:  # the sightings it carries are sightings
                if e.kind == "obs" and e.sig not in self.seen and self.ring.verify(e):
                    self.seen.add(e.sig)
                    self._take(e, now)
        else:
            table = s.prevotes if vote.kind == "prevote" else s.precommits
            by = table.setdefault(vote.round, {})
            if vote.robot in by:
                return False  # a second vote of one robot in one round: its first stands
            by[vote.robot] = vote
        s.active = True
        return True

    def candidate(self) -> Vote | None:
        """The value this robot would propose: the gesture whose ``evidence``-th sighting since
        the last decision came first, with those sightings as evidence; None without one."""
        if self._stale_candidate:
            self._candidate, self._stale_candidate = self._find_candidate(), False
        return self._candidate

    def _find_candidate(self) -> Vote | None:
        k, best = self.evidence, None
        by_gesture: dict[str, list[Vote]] = {}
        for robot, sightings in self.obs.items():
            firsts: dict[str, Vote] = {}
            for o in sightings:
                if o.stamp > self._threshold(o.gesture) and o.gesture not in firsts:
                    firsts[o.gesture] = o
            for g, o in firsts.items():
                by_gesture.setdefault(g, []).append(o)
        for g, sightings in sorted(by_gesture.items()):
            if len(sightings) >= k:
                sightings.sort(key=lambda o: (o.stamp, o.robot))
                key = (sightings[k - 1].stamp, g)
                if best is None or key < best[0]:
                    best = (key, g, sightings[:k])
        if best is None:
            return None
        _, g, evidence = best
        return Vote(kind="proposal", robot=self.me, stamp=max(o.stamp for o in evidence), height=self.height,
                    gesture=g, value=value_id(g, evidence), evidence=evidence)

    def valid(self, p: Vote) -> bool:
        """Whether proposal ``p``'s value may be decided at this height (the same answer at every
        robot that follows the protocol: it depends only on the value and the decisions so far):
        ``evidence`` robots (by default more than a third), each once, signed that they saw its
        gesture since the previous decision (a repeat of the previous decision's gesture: `repeat_gap_s` later)."""
        g, ev = p.gesture, p.evidence
        if g in (None, "None") or p.value != value_id(g, ev):
            return False
        if p.value in self._valid:  # (the id is the gesture's and the evidence's: one answer per id)
            return self._valid[p.value]
        ok = (self.evidence <= len(ev) <= self.n and len({e.robot for e in ev}) == len(ev)
              and all(e.kind == "obs" and e.gesture == g and e.stamp > self._threshold(g) and self.ring.verify(e) for e in ev))
        self._valid[p.value] = ok
        return ok

    def _after_another(self, p: Vote) -> bool:
        """Whether this robot holds evidence for another gesture whose ``evidence``-th sighting
        came before ``p``'s: a proposer that lost those sightings proposes out of order, and a
        robot that holds them prevotes nil (the next round's proposer may hold them too)."""
        mine = self.candidate()
        if mine is None or mine.gesture == p.gesture:
            return False
        k = self.evidence
        theirs = sorted(e.stamp for e in p.evidence)[k - 1]
        return sorted(e.stamp for e in mine.evidence)[k - 1] < theirs

    def _send(self, vote: Vote) -> None:
        """Sign ``vote``, take it as heard (this robot counts its own votes), queue it to send."""
        signed = self.ring.sign(vote)
        self.seen.add(signed.sig)
        self._take(signed, math.inf)
        out = [signed] if self.lie is None else [self.ring.sign(v) for v in self.lie(signed)]
        self._outbox.extend(out)

    def _vote(self, kind: str, value: Vote | None, now: float) -> None:
        s = self.s
        self._send(Vote(kind=kind, robot=self.me, stamp=now, height=self.height, round=s.round,
                        gesture=None if value is None else value.gesture, value=None if value is None else value.value))

    def _start_round(self, rnd: int, now: float) -> None:
        s = self.s
        s.round, s.step, s.active = rnd, PROPOSE, True
        s.timers[(PROPOSE, rnd)] = now + self.t.propose_s + rnd * self.t.per_round_s

    def _timeout(self, step: int, rnd: int, now: float) -> None:
        s = self.s
        if rnd != s.round:
            return
        if step == PROPOSE and s.step == PROPOSE:
            self._vote("prevote", None, now)
            s.step = PREVOTE
        elif step == PREVOTE and s.step == PREVOTE:
            self._vote("precommit", None, now)
            s.step = PRECOMMIT
        elif step == PRECOMMIT:
            self._start_round(rnd + 1, now)

    def _count(self, table: dict[int, dict[int, Vote]], rnd: int, value: str | None | type = ...) -> int:
        by = table.get(rnd, {})
        return len(by) if value is ... else sum(1 for v in by.values() if v.value == value)

    def _advance(self, now: float) -> None:
        """Apply every rule that can fire, until none can."""
        while self._rules(now):
            pass

    def _rules(self, now: float) -> bool:
        s, q = self.s, quorum(self.n)
        if not s.active:
            if self.candidate() is None:
                return False
            self._start_round(0, now)
            return True
        if s.timers.get((PROPOSE, s.round)) is None and s.step == PROPOSE and (PROPOSE, s.round) not in s.once:
            s.timers[(PROPOSE, s.round)] = now + self.t.propose_s + s.round * self.t.per_round_s
            s.once.add((PROPOSE, s.round))  # (a round entered on others' votes)
        r = s.round
        # the proposer proposes: the value it holds valid, else its own candidate
        if s.step == PROPOSE and self.proposer(self.height, r) == self.me and r not in s.proposed:
            value = s.valid_value or self.candidate()
            if value is not None:
                s.proposed.add(r)
                self._send(Vote(kind="proposal", robot=self.me, stamp=now, height=self.height, round=r,
                                gesture=value.gesture, value=value.value, evidence=value.evidence, valid_round=s.valid_round))
                return True
        p = s.proposals.get(r)
        if p is not None and s.step == PROPOSE:
            vr = p.valid_round
            if vr == -1:
                ok = self.valid(p) and not self._after_another(p) and (s.locked_round == -1 or s.locked_value == p.value)
                self._vote("prevote", p if ok else None, now)
                s.step = PREVOTE
                return True
            if 0 <= vr < r and self._count(s.prevotes, vr, p.value) >= q:
                ok = self.valid(p) and (s.locked_round <= vr or s.locked_value == p.value)
                self._vote("prevote", p if ok else None, now)
                s.step = PREVOTE
                return True
        if s.step == PREVOTE and self._count(s.prevotes, r) >= q and ("prevote-any", r) not in s.once:
            s.once.add(("prevote-any", r))
            s.timers[(PREVOTE, r)] = now + self.t.prevote_s + r * self.t.per_round_s
        if (p is not None and s.step >= PREVOTE and ("lock", r) not in s.once and self._count(s.prevotes, r, p.value) >= q
                and self.valid(p)):
            s.once.add(("lock", r))
            if s.step == PREVOTE:
                s.locked_value, s.locked_round = p.value, r
                self._vote("precommit", p, now)
                s.step = PRECOMMIT
            s.valid_value, s.valid_round = p, r
            return True
        if s.step == PREVOTE and self._count(s.prevotes, r, None) >= q:
            self._vote("precommit", None, now)
            s.step = PRECOMMIT
            return True
        if self._count(s.precommits, r) >= q and ("precommit-any", r) not in s.once:
            s.once.add(("precommit-any", r))
            s.timers[(PRECOMMIT, r)] = now + self.t.precommit_s + r * self.t.per_round_s
        for rnd, prop in s.proposals.items():  # a decision, in any round
            if self._count(s.precommits, rnd, prop.value) >= q and self.valid(prop):
                self._decide(prop, rnd, now)
                return True
        later = {}  # round -> robots heard in it, for rounds after this one
        for table in (s.prevotes, s.precommits):
            for rnd, by in table.items():
                if rnd > r:
                    later.setdefault(rnd, set()).update(by)
        for rnd, prop in s.proposals.items():
            if rnd > r:
                later.setdefault(rnd, set()).add(prop.robot)
        skip = [rnd for rnd, robots in later.items() if len(robots) >= weak(self.n)]
        if skip:
            self._start_round(max(skip), now)
            return True
        return False

    def _decide(self, prop: Vote, rnd: int, now: float) -> None:
        s = self.s
        precommits = [v for v in s.precommits[rnd].values() if v.value == prop.value]
        ev = prop.evidence
        d = Decided(height=self.height, gesture=prop.gesture, seen=max(e.stamp for e in ev), round=rnd,
                    voters=tuple(sorted(e.robot for e in ev)),
                    certificate=Certificate(height=self.height, proposal=prop, precommits=precommits))
        self.decided.append(d)
        self._new.append(d)
        self.after, self.last_gesture = d.seen, d.gesture
        self.height += 1
        self.s, self._valid, self._stale_candidate = _Height(), {}, True
        for vote in self.ahead.pop(self.height, []):
            self._take(vote, now)
        self.ahead = {h: v for h, v in self.ahead.items() if h > self.height}
