"""`hsi adapt` end to end through the CLI on a small folder, its bad inputs, the camera path with
injected frames, and the adapted file accepted by --weights and HSI_WEIGHTS."""

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from hsi.sources import read_image
from hsi.vision.cli import make_app
from hsi.vision.render import TRAIN_ANATOMY, render_frame

runner = CliRunner()


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory):
    """Eight frames each of three gestures, one subfolder per gesture (a subset of the classes)."""
    root = tmp_path_factory.mktemp("hand")
    rng = np.random.default_rng(0)
    anatomy = TRAIN_ANATOMY.sample(rng)
    for g in ("Fist", "Palm", "Peace"):
        (root / g).mkdir()
        for i in range(8):
            cv2.imwrite(str(root / g / f"{i:03d}.png"), render_frame(g, rng, anatomy=anatomy, shape=(240, 320)))
    return root


@pytest.fixture(scope="module")
def adapted(user_folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "mine.pt"
    r = runner.invoke(make_app(), ["adapt", str(user_folder), "--out", str(out), "--steps", "5", "--threads", "1"])
    assert r.exit_code == 0, r.output
    return out, json.loads(r.stdout.strip().splitlines()[-1])


def test_adapt_writes_weights_and_a_manifest(adapted, user_folder):
    out, summary = adapted
    assert out.is_file() and summary["weights"] == str(out)
    m = json.loads(out.with_suffix(".json").read_text())
    assert m["frames_per_class"] == {g: {"train": 6, "held_out": 2} for g in ("Fist", "Palm", "Peace")}
    assert set(m["classes_not_given"]) == {"C", "L", "Ok", "None"}
    assert m["base_weights"]["sha256"] and m["weights"]["sha256"] != m["base_weights"]["sha256"]
    for when in ("before", "after"):
        assert m["held_out_user_frames"][when]["n"] == 6
    # the manifest tells the truth: its figures are those of the weights it names on the held-out
    # frames (the last quarter of each class: frames 6 and 7)
    from hsi.vision import GestureClassifier

    held = [(g, read_image(p)) for g in ("Fist", "Palm", "Peace") for p in sorted((user_folder / g).iterdir())[6:]]
    for when, w in (("before", None), ("after", out)):
        clf = GestureClassifier.load(w)
        acc = float(np.mean([clf.predict(f).raw == g for g, f in held]))
        assert m["held_out_user_frames"][when]["accuracy"] == pytest.approx(acc), when
    assert m["subject_test_blocks"]["before"]["n"] > 200  # the dataset is on this machine: its test blocks
    assert "training blocks" in m["replay"]


def test_the_adapted_file_works_with_weights_and_hsi_weights(adapted, user_folder, monkeypatch):
    """--weights FILE and HSI_WEIGHTS=FILE both load the adapted weights: the probabilities they
    give are the adapted model's, not the shipped one's."""
    out, _ = adapted
    img = str(user_folder / "Fist" / "000.png")
    from hsi.sources import read_image
    from hsi.vision import GestureClassifier

    frame = read_image(img)
    mine, shipped = GestureClassifier.load(out).predict(frame), GestureClassifier.load().predict(frame)
    assert mine.probs != shipped.probs  # the fine-tuning changed the model
    r = runner.invoke(make_app(), ["classify", img, "--weights", str(out), "--json"])
    assert r.exit_code == 0, r.output
    got = json.loads(r.stdout)
    assert got["gesture"] == mine.gesture and abs(got["confidence"] - mine.confidence) < 1e-3
    monkeypatch.setenv("HSI_WEIGHTS", str(out))
    clf = GestureClassifier.load()
    assert clf.path == out and clf.predict(frame).probs == mine.probs
    r = runner.invoke(make_app(), ["classify", img, "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout) == got, r.output


@pytest.mark.slow  # a whole adaptation (about 40 s)
def test_adapt_teaches_a_new_person_without_forgetting(tmp_path, data_dir):
    """The real thing: a base model that never saw the stes person (trained on kojak alone), the
    first 40 frames of each of their gestures plus 40 of their unknown gestures (None), through
    `hsi adapt`. Their held-out frames (the set's own test files) are commanded right far more
    often, their unknown gestures command less, and the training subject's test blocks lose at
    most 1.5 points."""
    import shutil
    from pathlib import Path

    from hsi.vision import GestureClassifier
    from hsi.vision.training.evaluate import commands
    from hsi.vision.training.people import find_other_hands, stes

    other = find_other_hands()
    assert other is not None, "other-hands not found beside the silhouettes (or set HSI_OTHER_HANDS)"
    person = stes(other / "stes")
    base = Path(__file__).resolve().parents[2] / "weights" / "comparison" / "kojak_only.pt"
    user = tmp_path / "user"
    for g in person.classes:
        (user / g).mkdir(parents=True)
        first = sorted((s for s in person.split.train if s.label == g), key=lambda s: s.frame)[:40]
        for s in first:
            shutil.copy(s.path, user / g / s.path.name)
    out = tmp_path / "stes.pt"
    r = runner.invoke(make_app(), ["adapt", str(user), "--out", str(out), "--weights", str(base)])
    assert r.exit_code == 0, r.output
    frames = [read_image(s.path) for s in person.split.test]
    labels = [s.label for s in person.split.test]
    before, after = (commands(GestureClassifier.load(w), frames, labels) for w in (base, out))
    assert after["right"] > before["right"] + 0.1, (before, after)
    assert after["unknown_wrong"] < before["unknown_wrong"]
    m = json.loads(out.with_suffix(".json").read_text())
    assert m["frames_per_class"]["None"]["train"] > 0  # the None frames were taught, not refused
    assert m["subject_test_blocks"]["accuracy_drop_points"] <= 1.5


@pytest.mark.parametrize("args, match", [
    (["nowhere/at/all", "--out", "x.pt"], "bad source"),
    (["folder:/no/such/dir", "--out", "x.pt"], "not a folder"),
    (["video:v.mp4", "--out", "x.pt"], "--labels"),
    (["camera:0", "--labels", "l.txt", "--out", "x.pt"], "--labels goes with a video"),
    (["camera:0", "--gestures", "Fist,Banana", "--out", "x.pt"], "--gestures"),
])
def test_bad_input_is_one_line_and_exit_2(args, match, tmp_path):
    r = runner.invoke(make_app(), ["adapt", *args])
    assert r.exit_code == 2 and match in r.stderr, r.output
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.output


def test_too_few_frames_and_a_bad_label_file(tmp_path):
    (tmp_path / "Fist").mkdir()
    cv2.imwrite(str(tmp_path / "Fist" / "a.png"), render_frame("Fist", np.random.default_rng(1)))
    r = runner.invoke(make_app(), ["adapt", str(tmp_path), "--out", str(tmp_path / "x.pt")])
    assert r.exit_code == 2 and "too few frames" in r.stderr
    video = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (320, 240))
    for _ in range(5):
        writer.write(cv2.cvtColor(render_frame("Fist", np.random.default_rng(2)), cv2.COLOR_GRAY2BGR))
    writer.release()
    labels = tmp_path / "labels.txt"
    labels.write_text("# start end label\n0 1 Fist\n1 two Palm\n")
    r = runner.invoke(make_app(), ["adapt", f"video:{video}", "--labels", str(labels), "--out", str(tmp_path / "x.pt")])
    assert r.exit_code == 2 and "labels.txt:3" in r.stderr and "Traceback" not in r.output


def test_video_with_a_label_file(tmp_path):
    from hsi.vision.training.adapt import collect_video

    rng = np.random.default_rng(3)
    video = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (320, 240))
    for g in ["Fist"] * 10 + ["Palm"] * 10:
        writer.write(cv2.cvtColor(render_frame(g, rng, shape=(240, 320)), cv2.COLOR_GRAY2BGR))
    writer.release()
    labels = tmp_path / "labels.txt"
    labels.write_text("0.0 0.95 Fist\n1.05 2.0 palm   # lower case works\n")
    user = collect_video(video, labels)
    assert {g: len(v) for g, v in user.by_label.items()} == {"Fist": 10, "Palm": 9}


def test_camera_capture_with_injected_frames(tmp_path):
    """The interactive path: countdown then capture per gesture, from a fake camera that shows
    whatever gesture it was last asked for."""
    from dataclasses import dataclass

    from hsi.vision.training.adapt import collect_camera

    @dataclass
    class Frame:
        image: np.ndarray
        t: float

    asked = {"g": "None"}
    rng = np.random.default_rng(4)

    def camera():
        for i in range(10_000):
            g = asked["g"]
            yield Frame(render_frame(g, rng, shape=(120, 160)) if g != "None" else np.zeros((120, 160), np.uint8), i / 30)

    stages = []

    def show(prompt, sil, stage):
        stages.append((prompt, stage))
        if stage == "countdown":
            asked["g"] = prompt.split()[1]  # the person obeys the prompt
        elif stage == "done":
            asked["g"] = "None"

    user = collect_camera(camera(), ["Fist", "L"], seconds=1.0, countdown_s=0.5, show=show, save_dir=tmp_path / "f")
    assert set(user.by_label) == {"Fist", "L"} and all(len(v) == 30 for v in user.by_label.values())
    assert ("show Fist ... 1", "countdown") in stages and stages[-1][1] == "done"
    assert len(list((tmp_path / "f").glob("*.png"))) == 60
