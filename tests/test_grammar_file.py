"""The grammar as a file (`hsi.grammar_file`, `hsi.config.load_grammar`): the paper's is the
default, and each mistake a person makes in one is one line naming the file and the rule."""

import pytest

from hsi.config import CONFIG_DIR, AgentParams, ConfigError, load_grammar, load_world
from hsi.grammar_file import Cohesion, Hold, Turn

PAPER = """\
stop = "Palm"
resume = "Peace"
arm_timeout_s = 5.0

[[rule]]
sequence = ["Fist", "C"]
behaviour = "cohesion"
direction = "closer"

[[rule]]
sequence = ["Fist", "L"]
behaviour = "cohesion"
direction = "farther"
"""


def grammar_file(tmp_path, text: str):
    path = tmp_path / "g.toml"
    path.write_text(text)
    return path


def error_of(tmp_path, text: str) -> str:
    path = grammar_file(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_grammar(path)
    message = str(e.value)
    assert "\n" not in message and message.startswith(f"{path}: "), message
    return message.removeprefix(f"{path}: ")


def rule(sequence: str, behaviour: str = "hold", **args) -> str:
    lines = ["[[rule]]", "sequence = [" + ", ".join(f'"{g}"' for g in sequence.split()) + "]", f'behaviour = "{behaviour}"']
    return "\n".join(lines + [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in args.items()]) + "\n"


HEAD = 'stop = "Palm"\nresume = "Peace"\narm_timeout_s = 5.0\n'


def test_the_paper_grammar_is_the_default_and_its_file():
    g = load_grammar()
    assert g == load_grammar(CONFIG_DIR / "grammars" / "paper.toml") == load_grammar("paper")
    assert (g.stop, g.resume, g.arm_timeout_s) == ("Palm", "Peace", 5.0)
    assert g.rules == (Cohesion(sequence=("Fist", "C"), behaviour="cohesion", direction="closer"),
                       Cohesion(sequence=("Fist", "L"), behaviour="cohesion", direction="farther"))
    assert all(r.when == "stopped" for r in g.rules)  # the paper's: given while stopped
    assert AgentParams.from_world(load_world("testbed3"), 0).grammar == g


def test_the_digest_names_the_content_not_the_order_or_the_name(tmp_path):
    base = load_grammar(grammar_file(tmp_path, PAPER))
    assert base.digest == load_grammar().digest and len(base.digest) == 12
    (tmp_path / "swapped.toml").write_text(HEAD + 'name = "another"\n' + rule("Fist L", "cohesion", direction="farther")
                                           + rule("Fist C", "cohesion", direction="closer"))
    assert load_grammar(tmp_path / "swapped.toml").digest == base.digest
    swapped = HEAD + rule("Fist C", "cohesion", direction="farther") + rule("Fist L", "cohesion", direction="closer")
    for changed in (PAPER.replace("5.0", "4.0"), swapped,
                    PAPER.replace('stop = "Palm"', 'stop = "Ok"'), PAPER + 'when = "always"\n'):
        (tmp_path / "changed.toml").write_text(changed)
        assert load_grammar(tmp_path / "changed.toml").digest != base.digest, changed


def test_every_behaviour_with_its_arguments(tmp_path):
    text = HEAD + rule("Ok L", "turn", angle_deg=90.0) + rule("Ok C", "turn", angle_deg=-90) + rule("L L", "speed", factor=1.5) \
        + rule("C C", "speed", factor=0.5) + rule("Ok Fist", "formation", shape="wedge") + rule("Ok Ok", "return") \
        + rule("Fist Fist", "hold") + 'when = "always"\n'
    g = load_grammar(grammar_file(tmp_path, text))
    assert [r.behaviour for r in g.rules] == ["turn", "turn", "speed", "speed", "formation", "return", "hold"]
    assert g.rule(("Ok", "L")) == Turn(sequence=("Ok", "L"), behaviour="turn", angle_deg=90.0)
    assert g.rule(("Fist", "Fist")) == Hold(sequence=("Fist", "Fist"), behaviour="hold", when="always")
    assert [r.shown for r in g.open_after(("Ok",))] == ["Ok L", "Ok C", "Ok Fist", "Ok Ok"]


def test_a_missing_file_or_name_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="unknown grammar 'nope'; known: .*paper"):
        load_grammar("nope")
    with pytest.raises(ConfigError, match="config file not found"):
        load_grammar(tmp_path / "missing.toml")


# -- one test per mistake ----------------------------------------------------------------------
def test_an_unknown_gesture(tmp_path):
    assert error_of(tmp_path, HEAD + rule("Fist Thumb")) == \
        "rule 1 (Fist Thumb): unknown gesture 'Thumb' (known: C, Fist, L, Ok, Palm, Peace)"
    assert error_of(tmp_path, HEAD + rule("Fist C", "cohesion", direction="closer") + rule("fist L")).startswith(
        "rule 2 (fist L): unknown gesture 'fist'")  # (names are exact in a file)


def test_an_unknown_or_missing_behaviour(tmp_path):
    assert error_of(tmp_path, HEAD + rule("Fist C", "spin")) == \
        "rule 1 (Fist C): unknown behaviour 'spin' (known: cohesion, turn, speed, formation, return, hold)"
    assert error_of(tmp_path, HEAD + '[[rule]]\nsequence = ["Ok"]\n') == \
        "rule 1 (Ok): no behaviour (one of: cohesion, turn, speed, formation, return, hold)"


@pytest.mark.parametrize("behaviour, args, says", [
    ("cohesion", {"direction": "inwards"}, "direction: 'inwards': Input should be 'closer' or 'farther'"),
    ("cohesion", {}, "direction: missing"),
    ("turn", {"angle_deg": 0.0}, "angle_deg: a turn of 0 degrees is no turn"),
    ("turn", {"angle_deg": 270.0}, "angle_deg: Input should be less than or equal to 180"),
    ("turn", {"angle_deg": -180.0}, "angle_deg: Input should be greater than -180"),
    ("turn", {"angle_deg": "left"}, "angle_deg: Input should be a valid number, unable to parse string as a number"),
    ("turn", {"angle": 90.0}, "angle: not an argument of turn (its arguments: angle_deg)"),
    ("speed", {"factor": 1.0}, "factor: a factor of 1 changes nothing"),
    ("speed", {"factor": 0.0}, "factor: Input should be greater than or equal to 0.1"),
    ("speed", {"factor": float("inf")}, "factor: Input should be a finite number"),
    ("formation", {"shape": "circle"}, "shape: 'circle': Input should be 'line', 'grid', 'hex' or 'wedge'"),
    ("formation", {"shape": "grid", "columns": 0}, "columns: Input should be greater than or equal to 1"),
    ("hold", {"seconds": 3}, "seconds: not an argument of hold (its arguments: none)"),
    ("hold", {"when": "sometimes"}, "when: 'sometimes': Input should be 'stopped' or 'always'"),
])
def test_a_bad_argument(tmp_path, behaviour, args, says):
    text = HEAD + rule("Fist C", behaviour, **args)
    assert error_of(tmp_path, text) == f"rule 1 (Fist C): {says}"


def test_two_rules_with_the_same_sequence(tmp_path):
    assert error_of(tmp_path, PAPER + rule("Fist C", "hold")) == "rule 3 (Fist C): the same sequence as rule 1"


def test_a_rule_that_is_a_prefix_of_another(tmp_path):
    assert error_of(tmp_path, PAPER + rule("Fist", "hold")) == (
        "rule 3 (Fist): a prefix of rule 1 (Fist C): Fist would always complete first, and the two could never be told apart")
    assert error_of(tmp_path, HEAD + rule("Ok") + rule("Ok C L", "return")) == (
        "rule 2 (Ok C L): begins with rule 1 (Ok): Ok would always complete first, and the two could never be told apart")


@pytest.mark.parametrize("sequence, says", [
    ("Fist Palm", "Palm is the stop gesture: shown in a sequence it stops every robot at once, so the sequence can never complete"),
    ("Peace Fist", "Peace is the resume gesture: shown in a sequence it resumes at once, so the sequence can never complete"),
    ("Fist None", "None is the hand out of view, never an event: the sequence can never complete"),
])
def test_a_sequence_that_can_never_complete(tmp_path, sequence, says):
    assert error_of(tmp_path, HEAD + rule(sequence)) == f"rule 1 ({sequence}): {says}"


def test_an_empty_or_malformed_sequence(tmp_path):
    assert error_of(tmp_path, HEAD + '[[rule]]\nsequence = []\nbehaviour = "hold"\n') == "rule 1 (empty): sequence: no gesture in it"
    assert error_of(tmp_path, HEAD + '[[rule]]\nsequence = "Fist C"\nbehaviour = "hold"\n') == \
        "rule 1 (Fist C): sequence: a list of gestures, e.g. [\"Fist\", \"C\"]"
    assert error_of(tmp_path, HEAD + rule("Fist " * 9)).startswith("rule 1 (Fist Fist Fist Fist Fist Fist Fist Fist Fist): sequence:")


@pytest.mark.parametrize("head, says", [
    ('stop = "Palm"\nresume = "Palm"\narm_timeout_s = 5.0\n', "resume: Palm is the stop gesture too"),
    ('stop = "Stop"\nresume = "Peace"\narm_timeout_s = 5.0\n', "stop: 'Stop': Input should be"),
    ('stop = "None"\nresume = "Peace"\narm_timeout_s = 5.0\n', "stop: None is the hand out of view"),
    ('stop = "Palm"\nresume = "Peace"\n', "arm_timeout_s: missing"),
    ('stop = "Palm"\nresume = "Peace"\narm_timeout_s = -1.0\n', "arm_timeout_s: Input should be greater than 0"),
    ('stop = "Palm"\nresume = "Peace"\narm_timeout_s = 5.0\ntimeout = 3\n', "timeout: Extra inputs are not permitted"),
    (HEAD + "rule = 3\n", "rule: write each rule as a [[rule]] table"),
    (HEAD + "stop = 1\n", "invalid TOML"),
])
def test_a_bad_head(tmp_path, head, says):
    assert error_of(tmp_path, head).startswith(says)


def test_a_fuzz_plan_draws_from_the_grammar_and_the_papers_gives_the_plans_of_before(tmp_path):
    from hsi.operator.plan import fuzz_plan

    for seed in range(20):
        assert fuzz_plan(seed, 120, load_grammar()) == fuzz_plan(seed, 120)
    other = load_grammar(grammar_file(tmp_path, 'stop = "Ok"\nresume = "L"\narm_timeout_s = 5.0\n' + rule("Fist Fist C", "return")))
    shown = [g for seed in range(10) for step in fuzz_plan(seed, 120, other) for g in step.gestures]
    assert shown[0] == "L" and "Palm" not in shown[:1]
    plans = [fuzz_plan(seed, 120, other) for seed in range(10)]
    assert any(step.gestures[:3] == ("Fist", "Fist", "C") or step.gestures[1:4] == ("Fist", "Fist", "C") for p in plans for step in p)


# -- --grammar on the command line ---------------------------------------------------------------
@pytest.mark.parametrize("command", [["run", "--transport", "memory", "--eyes", "label", "--no-out"], ["robot", "--id", "0"],
                                     ["operator"], ["sweep", "--seeds", "0"]])
def test_a_bad_grammar_on_the_command_line_is_one_line_and_exit_code_2(tmp_path, command):
    from tests.processes import hsi

    path = grammar_file(tmp_path, HEAD + rule("Fist Thumb"))
    p = hsi(*command, "--grammar", str(path))
    assert p.returncode == 2 and p.stderr.strip() == f"error: {path}: rule 1 (Fist Thumb): unknown gesture 'Thumb' (known: C, Fist, L, Ok, Palm, Peace)"
    p = hsi(*command, "--grammar", "nope")
    assert p.returncode == 2 and p.stderr.strip().startswith("error: unknown grammar 'nope'; known: extended, paper")


def test_a_run_with_a_grammar_file_runs_it_and_says_its_digest():
    """testbed3 with the extended grammar and its own plan: the same run as the paper's (it holds
    the paper's rules), every robot's state naming the extended grammar's digest."""
    import asyncio

    from hsi.config import TransportConfig, with_grammar
    from hsi.messages import RobotState
    from hsi.nodes.run import RunOptions, run

    extended = load_grammar("extended")
    digests: set[str] = set()

    async def listen(bus, keys, clock):
        inbox = bus.subscribe({keys.state("*"): RobotState}, maxsize=1 << 16)
        while True:
            digests.add((await inbox.get())[1].grammar)

    cfg = load_world("testbed3")
    paper = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"))))
    s = asyncio.run(run(RunOptions(world=with_grammar(cfg, extended), transport=TransportConfig(kind="memory"), components=(listen,))))
    assert digests == {extended.digest} != {load_grammar().digest}
    assert s["success"] and {k: s[k] for k in ("reached", "min_clearance_m", "sim_time_s", "path_length_m")} == \
        {k: paper[k] for k in ("reached", "min_clearance_m", "sim_time_s", "path_length_m")}
