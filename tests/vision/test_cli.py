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


def test_classify_all_good_exits_zero(tmp_path):
    rng = np.random.default_rng(1)
    cv2.imwrite(str(tmp_path / "x.png"), render("L", rng))
    r = runner.invoke(make_app(), ["classify", str(tmp_path / "x.png")])
    assert r.exit_code == 0 and r.stdout.count("\n") == 1


def test_classify_with_bad_weights_is_one_line(tmp_path):
    w = tmp_path / "w.pt"
    w.write_text("nope")
    r = runner.invoke(make_app(), ["classify", str(tmp_path), "--weights", str(w)])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert r.stderr.strip().count("\n") == 0 and "weights" in r.stderr


def test_eval_folder_writes_png_and_json(tmp_path):
    rng = np.random.default_rng(3)
    for g in ("Fist", "Palm", "C"):
        (tmp_path / "imgs" / g).mkdir(parents=True)
        for i in range(3):
            cv2.imwrite(str(tmp_path / "imgs" / g / f"{i}.png"), render(g, rng))
    png = tmp_path / "cm.png"
    r = runner.invoke(make_app(), ["eval", str(tmp_path / "imgs"), "--png", str(png), "--json"])
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    assert report["n"] == 9 and set(report["per_class"]) >= {"Fist", "Palm", "C"}
    assert cv2.imread(str(png)) is not None


def test_eval_missing_folder_is_one_line(tmp_path):
    r = runner.invoke(make_app(), ["eval", str(tmp_path / "nope")])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.output
