"""The gesture grammar as a file (``configs/grammars/<name>.toml``, ``--grammar``): which gesture
sequence makes which behaviour, which gesture stops and which resumes, how long a sequence begun
waits for its next gesture. Pure: what a file says, and the checks it must pass; the sequence
machine that runs it is `hsi.swarm.grammar`, the behaviours `hsi.swarm.behaviours`.

    name = "paper"
    stop = "Palm"             # from any state: stop
    resume = "Peace"          # stopped: go
    arm_timeout_s = 5.0       # s a begun sequence waits for its next gesture

    [[rule]]
    sequence = ["Fist", "C"]
    behaviour = "cohesion"
    direction = "closer"

| behaviour   | arguments                                                  | what each robot does                       |
|-------------|------------------------------------------------------------|--------------------------------------------|
| `cohesion`  | ``direction``: ``closer`` or ``farther``                   | the spacing ``s`` one ``y_offset`` less or more |
| `turn`      | ``angle_deg``: in (-180, 180], not 0; positive turns left  | the direction of travel and the formation rotate |
| `speed`     | ``factor``: in [0.1, 10], not 1                            | its forward speed times ``factor``, within its limits |
| `formation` | ``shape``: ``line``, ``grid``, ``hex`` or ``wedge``; ``columns`` | its place in the new shape, same spacing |
| `return`    | -                                                          | back to the start line                     |
| `hold`      | -                                                          | stops where it is, until resumed           |

A rule may also say ``when``: ``"stopped"`` (the default and the paper's: the sequence is shown
after the stop gesture, and the swarm resumes on the resume gesture) or ``"always"`` (also while
the swarm moves, which keeps moving while the sequence is shown: a turn on the move, a hold).

`parse` checks what a person gets wrong and says it in one line naming the file and the rule,
``<file>: rule N (<sequence>): <what is wrong>``: an unknown gesture or behaviour, a bad
argument, two rules with the same sequence, a rule that is a prefix of another (the shorter one
would always complete first: the two could never be told apart), a sequence that can never
complete (it holds the stop or the resume gesture, which act at once, or ``None``, the hand out
of view, which is never an event). Every robot of a swarm must hold the same grammar:
`Grammar.digest` names its content (the rules in any order, not the name or the comments).
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator

from hsi import GESTURES, Gesture
from hsi.lattice import Shape

SHOWN = tuple(g for g in GESTURES if g != "None")
"""The gestures a sequence can hold: every label but None (no hand)."""
MAX_SEQUENCE = 8


class GrammarError(ValueError):
    """A grammar file's mistake, in one line naming the file (and the rule). `hsi.config.load_grammar`
    raises it as `hsi.config.ConfigError`."""


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class _Rule(_Frozen):
    sequence: tuple[Gesture, ...] = Field(min_length=1, max_length=MAX_SEQUENCE, description="the gestures, in order")
    when: Literal["stopped", "always"] = Field("stopped", description="stopped: only while the swarm is stopped (the "
                                               "paper's); always: also while it moves")

    @property
    def shown(self) -> str:
        return " ".join(self.sequence)


class Cohesion(_Rule):
    """The paper's cohesion step: every robot's spacing ``s`` one ``y_offset`` less (closer) or more (farther)."""

    behaviour: Literal["cohesion"]
    direction: Literal["closer", "farther"]


class Turn(_Rule):
    """The direction of travel rotates by ``angle_deg`` (positive: to the left, counter-clockwise);
    the formation rotates with it, about the swarm's planned centre."""

    behaviour: Literal["turn"]
    angle_deg: float = Field(gt=-180, le=180, allow_inf_nan=False, description="degrees, positive to the left")

    @field_validator("angle_deg")
    @classmethod
    def _turns(cls, v: float) -> float:
        if v == 0:
            raise ValueError("a turn of 0 degrees is no turn")
        return v


class Speed(_Rule):
    """Every robot's forward speed times ``factor``, within its limits."""

    behaviour: Literal["speed"]
    factor: float = Field(ge=0.1, le=10, allow_inf_nan=False, description="more than 1: faster; less: slower")

    @field_validator("factor")
    @classmethod
    def _changes(cls, v: float) -> float:
        if v == 1:
            raise ValueError("a factor of 1 changes nothing")
        return v


class Formation(_Rule):
    """Every robot takes its place in another shape (`hsi.lattice`), at the same spacing."""

    behaviour: Literal["formation"]
    shape: Shape
    columns: int | None = Field(None, ge=1, le=10_000, description="robots per row of a grid or hex (default ceil(sqrt(N)))")


class Return(_Rule):
    """The swarm heads back to the start line."""

    behaviour: Literal["return"]


class Hold(_Rule):
    """Every robot stops where it is until the resume gesture (as the stop gesture does, but as a rule)."""

    behaviour: Literal["hold"]


Rule = Annotated[Union[Cohesion, Turn, Speed, Formation, Return, Hold], Field(discriminator="behaviour")]
BEHAVIOURS = {c.model_fields["behaviour"].annotation.__args__[0]: c for c in (Cohesion, Turn, Speed, Formation, Return, Hold)}
_RULE = TypeAdapter(Rule)


class Grammar(_Frozen):
    """A gesture grammar: its rules, its stop and resume gestures and its arm timeout. Build it
    with `parse` (the file's checks); `digest` names its content."""

    name: str = Field("", max_length=64, description="what the file calls it (not part of the digest)")
    stop: Gesture = Field(description="from any state: every robot stops, a begun sequence is forgotten")
    resume: Gesture = Field(description="a stopped robot goes")
    arm_timeout_s: float = Field(gt=0, le=3600, allow_inf_nan=False, description="s a begun sequence waits for its next gesture")
    rules: tuple[Rule, ...] = ()

    @property
    def canonical(self) -> str:
        """The content that makes two grammars the same: stop, resume, timeout and the rules
        sorted by sequence, as compact JSON."""
        body = self.model_dump(mode="json", exclude={"name"})
        body["rules"] = sorted(body["rules"], key=lambda r: r["sequence"])
        return json.dumps(body, sort_keys=True, separators=(",", ":"))

    @property
    def digest(self) -> str:
        """12 hex digits of the canonical content's SHA-256: the same digest, the same grammar."""
        return hashlib.sha256(self.canonical.encode()).hexdigest()[:12]

    def rule(self, sequence: tuple[str, ...]) -> Rule | None:
        return next((r for r in self.rules if r.sequence == tuple(sequence)), None)

    def open_after(self, shown: tuple[str, ...]) -> list[Rule]:
        """The rules a robot that has shown ``shown`` of a sequence can still complete."""
        k = len(shown)
        return [r for r in self.rules if len(r.sequence) > k and r.sequence[:k] == tuple(shown)]


# -- reading a file --------------------------------------------------------------------------
def parse(data: dict, where: str) -> Grammar:
    """A grammar from a file's TOML table (``where``: the file, for the messages); `GrammarError`
    with one line for anything wrong."""
    if not isinstance(data, dict):
        raise GrammarError(f"{where}: expected a table")
    data = dict(data)
    raw = data.pop("rule", [])
    if not isinstance(raw, list):
        raise GrammarError(f"{where}: rule: write each rule as a [[rule]] table")
    if "rules" in data:
        raise GrammarError(f"{where}: rules: write each rule as a [[rule]] table")
    try:
        head = Grammar.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise GrammarError(f"{where}: {loc}: {_message(err)}") from None
    if head.stop == head.resume:
        raise GrammarError(f"{where}: resume: {head.resume} is the stop gesture too")
    for name, g in (("stop", head.stop), ("resume", head.resume)):
        if g == "None":
            raise GrammarError(f"{where}: {name}: None is the hand out of view, never shown as a gesture")
    rules = [_one_rule(r, k, head, where) for k, r in enumerate(raw, start=1)]
    seen: dict[tuple[str, ...], int] = {}
    for k, r in enumerate(rules, start=1):
        for s, j in seen.items():
            if s == r.sequence:
                raise GrammarError(f"{where}: rule {k} ({r.shown}): the same sequence as rule {j}")
            shorter, longer = (s, r.sequence) if len(s) < len(r.sequence) else (r.sequence, s)
            if longer[:len(shorter)] == shorter:
                which = "a prefix of" if shorter is r.sequence else "begins with"
                raise GrammarError(f"{where}: rule {k} ({r.shown}): {which} rule {j} ({' '.join(s)}): "
                                   f"{' '.join(shorter)} would always complete first, and the two could never be told apart")
        seen[r.sequence] = k
    return head.model_copy(update={"rules": tuple(rules)})


def _one_rule(raw: object, k: int, head: Grammar, where: str) -> Rule:
    if not isinstance(raw, dict):
        raise GrammarError(f"{where}: rule {k}: expected a [[rule]] table")
    seq = raw.get("sequence")
    if not isinstance(seq, list) or not all(isinstance(g, str) for g in seq):
        shown = "?" if seq is None else str(seq)[:40]
        raise GrammarError(f"{where}: rule {k} ({shown}): sequence: a list of gestures, e.g. [\"Fist\", \"C\"]")
    at = f"{where}: rule {k} ({' '.join(seq) or 'empty'})"
    if not seq:
        raise GrammarError(f"{at}: sequence: no gesture in it")
    for g in seq:
        if g not in GESTURES:
            raise GrammarError(f"{at}: unknown gesture {g!r} (known: {', '.join(SHOWN)})")
        if g == "None":
            raise GrammarError(f"{at}: None is the hand out of view, never an event: the sequence can never complete")
        if g in (head.stop, head.resume):
            does = "stops every robot" if g == head.stop else "resumes"
            raise GrammarError(f"{at}: {g} is the {'stop' if g == head.stop else 'resume'} gesture: shown in a sequence "
                               f"it {does} at once, so the sequence can never complete")
    behaviour = raw.get("behaviour")
    if behaviour is None:
        raise GrammarError(f"{at}: no behaviour (one of: {', '.join(BEHAVIOURS)})")
    if behaviour not in BEHAVIOURS:
        raise GrammarError(f"{at}: unknown behaviour {behaviour!r} (known: {', '.join(BEHAVIOURS)})")
    try:
        return _RULE.validate_python(raw)
    except ValidationError as e:
        errors = e.errors()
        err = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])  # (a misspelt argument is also missing)
        loc = [str(p) for p in err["loc"]][1:]  # (the first is the behaviour's tag)
        if err["type"] == "extra_forbidden":
            allowed = [f for f in BEHAVIOURS[behaviour].model_fields if f not in ("sequence", "behaviour", "when")]
            raise GrammarError(f"{at}: {'.'.join(loc)}: not an argument of {behaviour} "
                               f"(its arguments: {', '.join(allowed) or 'none'})") from None
        field = ".".join(loc)
        raise GrammarError(f"{at}: {field + ': ' if field else ''}{_message(err)}") from None


def _message(err: dict) -> str:
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "literal_error":
        return f"{err['input']!r}: {msg}"
    if err["type"] == "missing":
        return "missing"
    return msg
