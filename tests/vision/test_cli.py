"""`classify` and `eval`: output format and error handling (never a traceback)."""

import json

import cv2
import numpy as np
from typer.testing import CliRunner

from hsi.vision.cli import make_app
from hsi.vision.render import render

runner = CliRunner()


def _images(tmp_path):
    rng = np.random.default_rng(0)
    (tmp_path / "b").mkdir()
    cv2.imwrite(str(tmp_path / "b" / "fist_001.png"), render("Fist", rng))
    cv2.imwrite(str(tmp_path / "a_palm.png"), render("Palm", rng))
    (tmp_path / "broken.jpg").write_bytes(b"\xff\xd8 definitely not a jpeg")
    return tmp_path


def test_classify_json_lines_and_per_file_errors(tmp_path):
    d = _images(tmp_path)
    r = runner.invoke(make_app(), ["classify", str(d), str(tmp_path / "missing.png"), "--json"])
    assert r.exit_code == 1
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert [x["path"] for x in lines] == sorted(x["path"] for x in lines)  # recursive, sorted
    assert {x["path"].rsplit("/", 1)[-1] for x in lines} == {"fist_001.png", "a_palm.png"}
    assert all(set(x) == {"path", "gesture", "confidence"} for x in lines)
    errors = r.stderr.splitlines()
    assert len(errors) == 2 and all(e.startswith("error: ") for e in errors)
    assert "Traceback" not in r.output


def test_classify_all_good_exits_zero(data_dir):
    """Real held-out frames (test blocks of the training subject) are named right, one line each."""
    names = {"fist_420.jpg": "Fist", "palm_425.jpg": "Palm", "peace_415.jpg": "Peace"}  # test blocks
    r = runner.invoke(make_app(), ["classify", *(str(data_dir / n) for n in names)])
    assert r.exit_code == 0 and r.stdout.count("\n") == 3
    got = {line.split("\t")[0].rsplit("/", 1)[-1]: line.split("\t")[1] for line in r.stdout.splitlines()}
    assert got == names


def test_classify_with_bad_weights_is_one_line(tmp_path):
    w = tmp_path / "w.pt"
    w.write_text("nope")
    r = runner.invoke(make_app(), ["classify", str(tmp_path), "--weights", str(w)])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert r.stderr.strip().count("\n") == 0 and "weights" in r.stderr


def test_eval_folder_writes_png_and_json(tmp_path, data_dir):
    """A folder of real held-out frames (one subfolder per label, four each): the counts, the
    accuracy and the confusion matrix are those of these frames, and the PNG is written."""
    import shutil

    frames = {"Fist": range(421, 425), "Palm": range(411, 415), "C": range(161, 165)}  # test blocks
    prefix = {"Fist": "fist", "Palm": "palm", "C": "C"}
    for g, nums in frames.items():
        (tmp_path / "imgs" / g).mkdir(parents=True)
        for i in nums:
            shutil.copy(data_dir / f"{prefix[g]}_{i:03d}.jpg", tmp_path / "imgs" / g / f"{i}.jpg")
    png = tmp_path / "cm.png"
    r = runner.invoke(make_app(), ["eval", str(tmp_path / "imgs"), "--png", str(png), "--json"])
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    assert report["n"] == 12
    assert {g: report["per_class"][g]["support"] for g in frames} == {"Fist": 4, "Palm": 4, "C": 4}
    assert report["accuracy"] >= 11 / 12  # held-out frames of the training subject
    assert np.array(report["confusion"]).sum() == 12
    png_img = cv2.imread(str(png))
    assert png_img is not None and png_img.shape[0] > 100


def test_eval_missing_folder_is_one_line(tmp_path):
    r = runner.invoke(make_app(), ["eval", str(tmp_path / "nope")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.output
