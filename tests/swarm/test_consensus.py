"""The swarm's agreement (`hsi.swarm.consensus`) on a simulated network of its own: every robot
a `Consensus`, votes delivered to every other robot (or lost, or held back by a partition),
each robot sending its own votes again every `RESEND_S` and the certificates of decisions a
robot behind lacks, as the bus driver (`hsi.swarm.onboard`) does."""

from __future__ import annotations

import random

import pytest

from hsi.messages import Vote
from hsi.swarm.consensus import Consensus, faults_tolerated, quorum, weak
from hsi.swarm.faults import liar
from hsi.swarm.signing import Keyring

DT, RESEND_S = 0.05, 0.5


class Net:
    def __init__(self, n: int, *, loss: float = 0.0, seed: int = 0, liars: tuple[int, ...] = (), secret: str = "test") -> None:
        self.ring = Keyring(secret, n)
        self.rng = random.Random(seed)
        self.loss = loss
        self.robots = [Consensus(i, n, self.ring, lie=liar(random.Random(seed * 100 + i), n) if i in liars else None)
                       for i in range(n)]
        self.liars = set(liars)
        self.cut: set[int] = set()  # robots that hear nothing and are heard by nobody
        self.now = 0.0
        self.sent = 0

    def honest(self) -> list[Consensus]:
        return [c for c in self.robots if c.me not in self.liars]

    def sequences(self, who=None) -> list[list[str]]:
        return [[d.gesture for d in c.decided] for c in (who or self.honest())]

    def _deliver(self, src: int, votes: list[Vote]) -> None:
        for c in self.robots:
            if c.me == src or src in self.cut or c.me in self.cut:
                continue
            for v in votes:
                self.sent += 1
                if self.rng.random() >= self.loss:
                    c.receive(v, self.now)

    def run(self, until: float, sightings: dict[float, dict[int, str]] = {}) -> None:
        """Advance to ``until`` s; ``sightings[t][robot]`` is what robot's camera reports at t."""
        pending = sorted(sightings.items())
        k = 0
        while self.now < until - 1e-9:
            self.now = round(self.now + DT, 9)
            while pending and pending[0][0] <= self.now:
                _, seen = pending.pop(0)
                for robot, gesture in seen.items():
                    self.robots[robot].observe(gesture, self.now, 0.9, self.now)
            k += 1
            for c in self.robots:
                c.tick(self.now)
            for c in self.robots:
                self._deliver(c.me, c.take_outbox())
            if k % round(RESEND_S / DT) == 0:
                for c in self.robots:
                    self._deliver(c.me, c.own_votes())
                    for other in self.robots:  # certificates for a robot behind
                        if other.height < c.height and other.me not in self.cut and c.me not in self.cut:
                            cert = c.certificate(other.height)
                            if self.rng.random() >= self.loss:
                                other.adopt(cert, self.now)


def everyone(n: int, gesture: str) -> dict[int, str]:
    return {i: gesture for i in range(n)}


def test_the_thresholds_of_n_robots():
    # more than two thirds and more than a third; f faulty robots with 3f < n
    assert [(quorum(n), weak(n), faults_tolerated(n)) for n in (1, 3, 4, 10, 30)] == [
        (1, 1, 0), (3, 2, 0), (3, 2, 1), (7, 4, 3), (21, 11, 9)]


def test_every_robot_decides_what_all_of_them_saw():
    net = Net(10)
    net.run(2.0, {0.2: everyone(10, "Peace")})
    assert net.sequences(net.robots) == [["Peace"]] * 10
    assert len({c.decided[0].certificate.proposal.value for c in net.robots}) == 1


def test_robots_that_saw_nothing_follow_the_ones_that_did():
    n = 10
    net = Net(n)
    net.run(2.0, {0.2: {i: "Fist" for i in range(weak(n))}})  # the others were occluded or too far
    assert net.sequences() == [["Fist"]] * n
    assert net.robots[9].decided[0].voters == tuple(range(weak(n)))


def test_what_only_a_third_saw_is_not_decided():
    n = 10
    net = Net(n)
    net.run(3.0, {0.2: {i: "Fist" for i in range(weak(n) - 1)}})  # 3 of 10: could be 3 broken cameras
    assert net.sequences() == [[]] * n
    assert net.sent == 0 or all(v.kind == "obs" for c in net.robots for v in c.own_votes())


def test_a_sequence_is_decided_in_the_order_it_was_shown():
    n = 7
    shown = {0.2: everyone(n, "Peace"), 1.6: everyone(n, "Palm"), 3.0: everyone(n, "Fist"), 4.4: everyone(n, "C"),
             5.8: everyone(n, "Fist"), 7.2: everyone(n, "C"), 8.6: everyone(n, "Peace")}
    net = Net(n)
    net.run(10.0, shown)
    assert net.sequences() == [["Peace", "Palm", "Fist", "C", "Fist", "C", "Peace"]] * n


def test_one_sighting_of_one_hand_is_one_command():
    n = 4
    # the filter of two robots let the gesture go and took it again (a flicker) 0.3 s later
    net = Net(n)
    net.run(3.0, {0.2: everyone(n, "Fist"), 0.5: {0: "Fist", 1: "Fist"}})
    assert net.sequences() == [["Fist"]] * n


@pytest.mark.parametrize("n", [4, 10, 13])
def test_broken_cameras_that_always_say_fist_change_nothing(n):
    k = faults_tolerated(n)
    stuck = range(n - k, n)
    net = Net(n)
    shown = {t: {i: "Fist" for i in stuck} for t in (0.1, 1.3, 2.5, 3.7, 4.9)}  # again and again
    shown[0.4] = {i: "Peace" for i in range(n - k)}
    shown[3.0] = {i: "Palm" for i in range(n - k)}
    net.run(6.0, shown)
    assert net.sequences(net.robots) == [["Peace", "Palm"]] * n


@pytest.mark.parametrize("n", [4, 7, 10])
def test_liars_cannot_change_what_the_honest_robots_decide(n):
    k = faults_tolerated(n)
    liars = tuple(range(k))  # robot 0, the first proposer, among them
    honest_sees = {0.2: {i: "Peace" for i in range(k, n)}, 1.6: {i: "Fist" for i in range(k, n)},
                   3.0: {i: "L" for i in range(k, n)}}
    net = Net(n, liars=liars, seed=3)
    net.run(8.0, honest_sees)
    assert net.sequences() == [["Peace", "Fist", "L"]] * (n - k)
    assert any(c.decided[0].round > 0 for c in net.honest())  # the lying proposer cost a round



@pytest.mark.parametrize("seed", range(10))
def test_lost_messages_delay_decisions_but_never_split_the_swarm(seed):
    n = 10
    rng = random.Random(seed)
    shown = {}
    for j, g in enumerate(["Peace", "Palm", "Fist", "C", "Peace"]):  # each robot sees each gesture with p = 0.7
        shown[0.2 + 1.4 * j] = {i: g for i in range(n) if rng.random() < 0.7}
    lossless, lossy = Net(n, seed=seed), Net(n, loss=0.3, seed=seed)
    lossless.run(12.0, shown)
    lossy.run(12.0, shown)
    seqs = lossy.sequences()
    assert all(s == seqs[0] for s in seqs), seqs
    assert seqs[0] == lossless.sequences()[0] == ["Peace", "Palm", "Fist", "C", "Peace"]


def test_a_robot_cut_off_fetches_the_decisions_it_missed():
    n = 7
    net = Net(n)
    net.cut = {6}
    net.run(4.0, {0.2: everyone(n, "Peace"), 1.6: everyone(n, "Fist")})
    assert net.robots[6].decided == [] and net.sequences(net.robots[:6]) == [["Peace", "Fist"]] * 6
    net.cut = set()
    net.run(5.5)
    assert net.sequences(net.robots) == [["Peace", "Fist"]] * n


def test_a_forged_or_altered_vote_is_refused():
    ring = Keyring("test", 4)
    c = Consensus(0, 4, ring)
    good = ring.sign(Vote(kind="obs", robot=1, stamp=0.1, gesture="Fist"))
    altered = good.model_copy(update={"gesture": "Palm"})
    forged = Keyring("another swarm", 4).sign(Vote(kind="obs", robot=2, stamp=0.1, gesture="Fist"))
    assert not c.receive(altered, 0.2) and not c.receive(forged, 0.2)
    assert c.invalid == 2 and c.obs == {}
    assert c.receive(good, 0.2) and not c.receive(good, 0.2)  # a relayed copy is no news


def test_a_proposal_with_too_little_evidence_is_not_valid():
    n = 4
    ring = Keyring("test", n)
    c = Consensus(1, n, ring)
    obs = [ring.sign(Vote(kind="obs", robot=r, stamp=0.1, gesture="Fist")) for r in range(n)]
    from hsi.swarm.consensus import value_id

    def proposal(evidence):
        return Vote(kind="proposal", robot=0, stamp=0.2, gesture="Fist", value=value_id("Fist", evidence), evidence=evidence)

    assert c.valid(proposal(obs[:weak(n)]))
    assert not c.valid(proposal(obs[:1]))  # one robot (a liar, maybe)
    assert not c.valid(proposal([obs[0], obs[0]]))  # the same robot twice
    palm = ring.sign(Vote(kind="obs", robot=2, stamp=0.1, gesture="Palm"))
    assert not c.valid(proposal([obs[0], palm]))  # evidence of another gesture
