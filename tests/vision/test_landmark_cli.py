"""`hsi classify/eval/adapt/train --recognizer landmarks` on real colour photos: output, errors in
one line (exit 2 for a bad model file or nothing readable), never a traceback."""

from __future__ import annotations

import json
import shutil

import pytest
from typer.testing import CliRunner

from hsi.vision.cli import make_app
from hsi.vision.training.landmark_data import find_rgb_hands

runner = CliRunner()


@pytest.fixture(scope="module")
def rgb_dir():
    try:
        return find_rgb_hands()
    except ValueError as e:
        pytest.fail(str(e), pytrace=False)


def _some(rgb_dir, where: str, n: int):
    return sorted((rgb_dir / where).iterdir(), key=lambda p: p.name)[:n]


def test_classify_json_lines(rgb_dir, tmp_path):
    """One JSON object per photo with the silhouette command's fields and the landmark ones; an
    unreadable file is one error line and exit 1 at the end."""
    palm, peace, none = (_some(rgb_dir, w, 10)[7] for w in ("habul/Palm", "hands4all/Peace", "thanakrit/None"))
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"\xff\xd8 not a jpeg")
    r = runner.invoke(make_app(), ["classify", str(palm), str(peace), str(none), str(broken),
                                   "--recognizer", "landmarks", "--json"])
    assert r.exit_code == 1 and "Traceback" not in r.output
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert [x["path"] for x in lines] == [str(palm), str(peace), str(none)]
    assert all(set(x) == {"path", "gesture", "confidence", "raw", "reason", "hand", "handedness", "presence"}
               for x in lines)
    assert [x["gesture"] for x in lines[:2]] == ["Palm", "Peace"] and lines[2]["gesture"] == "None"
    assert all(x["hand"] and x["handedness"] in ("left", "right") for x in lines[:2])
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: ") and "broken.jpg" in r.stderr


@pytest.mark.slow  # loads torch and the CNN
def test_classify_default_is_still_the_silhouette_one(rgb_dir):
    r = runner.invoke(make_app(), ["classify", str(_some(rgb_dir, "habul/Palm", 1)[0]), "--json"])
    assert r.exit_code == 0 and set(json.loads(r.stdout)) == {"path", "gesture", "confidence"}


@pytest.mark.parametrize("content", [None, b"PK\x03\x04 broken", b"hello"])
def test_bad_model_file_is_one_line_exit_2(rgb_dir, tmp_path, content):
    w = tmp_path / "model.npz"
    if content is not None:
        w.write_bytes(content)
    photo = str(_some(rgb_dir, "habul/Palm", 1)[0])
    for cmd in (["classify", photo], ["eval", str(tmp_path)]):
        r = runner.invoke(make_app(), [*cmd, "--recognizer", "landmarks", "--weights", str(w)])
        assert r.exit_code == 2 and "Traceback" not in r.output
        assert r.stderr.startswith("error: ") and r.stderr.strip().count("\n") == 0 and "model.npz" in r.stderr


def test_a_non_image_alone_is_one_line_exit_2(tmp_path):
    txt = tmp_path / "notes.txt"
    txt.write_text("not an image")
    r = runner.invoke(make_app(), ["classify", str(txt), "--recognizer", "landmarks"])
    assert r.exit_code == 2 and r.stderr.strip().count("\n") == 0 and "Traceback" not in r.output


def test_eval_on_a_folder_in_the_rgb_hands_layout(rgb_dir, tmp_path):
    """Two photos per label of two sets, copied as SET/LABEL/LETTER_N.jpg: the report counts
    them per set and per class, and writes the confusion PNG."""
    for s in ("habul", "hawkcodesz"):
        for lab in ("C", "Fist", "L", "None", "Ok", "Palm", "Peace"):
            (tmp_path / "d" / s / lab).mkdir(parents=True)
            for p in _some(rgb_dir, f"{s}/{lab}", 2):
                shutil.copy(p, tmp_path / "d" / s / lab / p.name)
    png = tmp_path / "cm.png"
    r = runner.invoke(make_app(), ["eval", "--recognizer", "landmarks", "--data", str(tmp_path / "d"),
                                   "--png", str(png), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert rep["all"]["photos"] == 28 and set(rep["per_set"]) == {"habul", "hawkcodesz"}
    assert rep["all"]["gesture_photos"] == 24 and rep["all"]["none_photos"] == 4
    assert sum(map(sum, rep["confusion"])) == 28 and png.is_file()
    assert rep["all"]["right"] >= 0.75  # photos the shipped model trained on: a bar against breakage


def test_eval_folder_of_letters_without_label_folders(rgb_dir, tmp_path):
    """Files named by their ASL letter alone (A_3.jpg: a Fist) are labelled by the README's table."""
    for where in ("habul/Fist", "habul/Ok"):
        for p in _some(rgb_dir, where, 2):
            shutil.copy(p, tmp_path / p.name)
    r = runner.invoke(make_app(), ["eval", str(tmp_path), "--recognizer", "landmarks", "--json",
                                   "--png", str(tmp_path / "cm.png")])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert set(rep["all"]["per_class_right"]) == {"Fist", "Ok"} and rep["all"]["photos"] == 4


@pytest.mark.slow
def test_adapt_from_a_folder_writes_a_model_that_classify_reads(rgb_dir, tmp_path):
    """`hsi adapt DIR --recognizer landmarks`: 6 photos per label of one set; the adapted file
    loads in `hsi classify --weights` and its manifest says how the held-out frames went."""
    for lab in ("C", "Fist", "L", "None", "Ok", "Palm", "Peace"):
        (tmp_path / "me" / lab).mkdir(parents=True)
        for p in _some(rgb_dir, f"hands4all/{lab}", 6):
            shutil.copy(p, tmp_path / "me" / lab / p.name)
    out = tmp_path / "mine.npz"
    r = runner.invoke(make_app(), ["adapt", str(tmp_path / "me"), "--recognizer", "landmarks", "--out", str(out)])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout.splitlines()[-1])
    assert summary["weights"] == str(out) and out.is_file() and out.with_suffix(".json").is_file()
    assert summary["held_out_after"] is not None and summary["held_out_after"] >= 0.8
    photo = _some(rgb_dir, "hands4all/Palm", 30)[-1]
    r = runner.invoke(make_app(), ["classify", str(photo), "--recognizer", "landmarks", "--weights", str(out),
                                   "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["gesture"] == "Palm"
