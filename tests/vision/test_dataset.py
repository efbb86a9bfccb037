from collections import Counter

import cv2
import numpy as np
import pytest

from hsi.sources import label_of
from hsi.vision.dataset import DatasetError, find_data_dir, list_samples, none_silhouettes
from hsi.vision.training.data import split_blocks


def test_prefixes_map_to_project_labels():
    assert [label_of(p) for p in ("C", "fist", "L", "okay", "palm", "peace")] == ["C", "Fist", "L", "Ok", "Palm", "Peace"]
    assert label_of("banana") is None


def test_missing_dataset_is_one_clear_line(monkeypatch, tmp_path):
    monkeypatch.setenv("HSI_DATA", str(tmp_path / "nowhere"))
    with pytest.raises(DatasetError) as e:
        find_data_dir()
    assert "HSI_DATA" in str(e.value) and "\n" not in str(e.value)


def test_subfolders_and_prefixes_both_label(tmp_path):
    img = np.zeros((20, 20), np.uint8)
    (tmp_path / "Palm").mkdir()
    cv2.imwrite(str(tmp_path / "Palm" / "a.png"), img)
    cv2.imwrite(str(tmp_path / "okay_007.jpg"), img)
    cv2.imwrite(str(tmp_path / "holiday.jpg"), img)  # no label: ignored
    got = {(s.path.name, s.label, s.frame) for s in list_samples(tmp_path)}
    assert got == {("a.png", "Palm", 1), ("okay_007.jpg", "Ok", 7)}


@pytest.fixture(scope="module")
def samples(data_dir):
    return list_samples(data_dir)


def test_dataset_counts(samples):
    counts = Counter(s.label for s in samples)
    assert set(counts) == {"C", "Fist", "L", "Ok", "Palm", "Peace"}
    assert sum(counts.values()) == len(samples) > 2000


@pytest.mark.parametrize("guard", [0, 3])
def test_split_is_by_contiguous_blocks_without_frame_leakage(samples, guard):
    split = split_blocks(samples, val_fraction=0.1, test_fraction=0.1, block_frames=24, guard_frames=guard)
    assert split.val and split.test
    for lab in {s.label for s in samples}:
        tr = {s.frame for s in split.train if s.label == lab}
        va = {s.frame for s in split.val if s.label == lab}
        te = {s.frame for s in split.test if s.label == lab}
        assert va and te and not (tr & va) and not (tr & te) and not (va & te)
        held = np.array(sorted(va | te))
        # no training frame within `guard` frame numbers of a held-out frame
        assert min(np.abs(held - f).min() for f in tr) > guard
        # held-out frames come in runs of consecutive numbers, not scattered
        for part in (va, te):
            runs = 1 + int(np.sum(np.diff(sorted(part)) > 1))
            assert runs <= max(1, len(part) // 12)


def test_split_is_deterministic(samples):
    a = split_blocks(samples, val_fraction=0.1, test_fraction=0.1, block_frames=24, guard_frames=3)
    b = split_blocks(list(reversed(samples)), val_fraction=0.1, test_fraction=0.1, block_frames=24, guard_frames=3)
    assert [s.path for s in a.test] == [s.path for s in b.test]


def test_generated_none_frames_are_dark():
    nones = none_silhouettes(50, seed=0)
    assert nones.shape == (50, 240, 240)
    assert (nones > 0).mean() < 0.02
