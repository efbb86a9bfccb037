"""Vision commands for the `hsi` typer app: `train`, `eval`, `classify`, `adapt`, `export`.

`register(app)` adds the first four; `hsi.cli` adds `export_cmd` beside them. The commands only
parse arguments and call library functions; every user error (missing folder, unreadable file,
bad weights) ends in one line on stderr and a non-zero exit code, never a traceback.

`train`, `eval`, `classify` and `adapt` take `--recognizer`: `silhouette` (the default: the
paper's SqueezeNet over black-and-white silhouettes) or `landmarks` (hand landmarks from a colour
frame, then the landmark gesture model: `hsi.vision.landmarks.recognizer`). With `landmarks`,
`--weights` names a landmark gesture model (`.npz`, default weights/gesture_landmarks.npz).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from hsi import GESTURES
from hsi.config import Recognizer  # (the one enum of the choice, for these commands and the operator's alike)


RECOGNIZER_HELP = "silhouette (black-and-white silhouettes, the paper's) or landmarks (hand landmarks of a colour frame)"


def _fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def _load_classifier(weights: Optional[Path]):
    """The classifier for `weights`: torch for a `.pt` file, onnxruntime for a `.onnx` one."""
    from hsi.vision.loader import load_classifier

    try:
        return load_classifier(weights)
    except ValueError as e:
        _fail(str(e))


def _load_recognizer(weights: Optional[Path]):
    """The landmark recognizer for still photos (no tracking between them), or a one-line exit 2."""
    from hsi.vision.landmarks.recognizer import load_recognizer

    try:
        return load_recognizer(weights, threads=1, tracking=False)
    except ValueError as e:
        _fail(str(e))


def _train_landmarks(data: Optional[Path], landmarks: Optional[Path], out: Path, seed: Optional[int],
                     epochs: Optional[int]) -> None:
    """`hsi train --recognizer landmarks`: the landmark cache of the photos (made once when
    missing), the model, its manifest."""
    from hsi.vision.training.landmark_data import find_rgb_hands, load_or_build
    from hsi.vision.training.landmark_train import LandmarkTrainConfig, train_model

    try:
        root = find_rgb_hands(data)
        hands, cache = load_or_build(root, landmarks, log=lambda m: typer.echo(m, err=True))
        cfg = LandmarkTrainConfig(**{k: v for k, v in {"seed": seed, "epochs": epochs}.items() if v is not None})
        model = train_model(hands, cfg, provenance={"data": root.name, "landmark_cache": cache.name})
        path = model.save(out / "gesture_landmarks.npz")
    except (ValueError, OSError) as e:
        _fail(str(e).splitlines()[0] if str(e) else type(e).__name__)
    t = model.meta["training"]
    manifest = {"weights": str(path), "parameters": model.parameters, "reject": model.reject.model_dump(), **t}
    path.with_suffix(".json").write_text(json.dumps(manifest, indent=2))
    oof = t["out_of_fold_scores"] or {}
    typer.echo(json.dumps({"weights": str(path), "manifest": str(path.with_suffix(".json")), "seconds": t["seconds"],
                           "sets": t["sets"], "reject": model.reject.model_dump(), "oof_right": oof.get("right"),
                           "oof_none_commanded": oof.get("none_commanded"),
                           "oof_wrong": oof.get("wrong")}))


def train_cmd(
    preset: str = typer.Option("fast", help="training preset: fast (shipped default), paper, squeezenet11, no-user-augment, no-render"),
    data: Optional[Path] = typer.Option(None, help="dataset folder (default: $HSI_DATA or ../shared/datasets/silhouettes)"),
    out: Path = typer.Option(Path("weights"), help="folder for the weights file and manifest.json"),
    other_hands: Optional[Path] = typer.Option(None, "--other-hands", help="folder of other people's hands "
                                               "(default: $HSI_OTHER_HANDS or ../shared/datasets/other-hands)"),
    people: Optional[str] = typer.Option(None, help="hand sets to train on, comma-separated (default: the preset's, "
                                         "kojak,emojinator,stes); kojak is required"),
    epochs: Optional[int] = typer.Option(None, min=1, help="override the preset's epoch count"),
    seed: Optional[int] = typer.Option(None, help="override the preset's seed"),
    threads: Optional[int] = typer.Option(None, min=1, help="torch threads (preset default: 1)"),
    recognizer: Recognizer = typer.Option(Recognizer.SILHOUETTE, help=RECOGNIZER_HELP),
    landmarks: Optional[Path] = typer.Option(None, help="landmarks: the landmark cache of --data's photos (default "
                                             "runs/landmarks/FOLDER-landmarks.npz, made once when missing)"),
) -> None:
    """Train the gesture classifier (seeded, reproducible) and write weights + manifest. With
    --recognizer landmarks: the landmark gesture model on colour photos (--data, default
    ../shared/datasets/rgb-hands), its reject rule chosen leaving one set out, in seconds."""
    if recognizer is Recognizer.LANDMARKS:
        _train_landmarks(data, landmarks, out, seed, epochs)
        return
    from hsi.vision.config import TrainConfig
    from hsi.vision.dataset import DatasetError
    from hsi.vision.training.train import train

    try:
        cfg = TrainConfig.preset(preset)
        names = tuple(n.strip() for n in people.split(",") if n.strip()) if people is not None else None
        update = {k: v for k, v in {"epochs": epochs, "seed": seed, "threads": threads, "people": names}.items()
                  if v is not None}
        cfg = cfg.model_copy(update=update)
        result = train(cfg, data_dir=data, out=out, progress=sys.stderr.isatty(), other_dir=other_hands)
    except (DatasetError, ValueError, OSError) as e:
        _fail(str(e))
    typer.echo(json.dumps({"weights": str(out / result["weights"]["file"]), "sha256": result["weights"]["sha256"],
                           "val_accuracy": result["val"]["accuracy"], "test_accuracy": result["test"]["accuracy"],
                           "rendered_accuracy": result["rendered"]["accuracy"]}))


def eval_cmd(
    directory: Optional[Path] = typer.Argument(None, help="labelled images (subfolders by label or dataset "
                                               "prefixes); default: the held-out test blocks of the dataset"),
    weights: Optional[Path] = typer.Option(None, help="weights file (default: shipped)"),
    png: Path = typer.Option(Path("runs/vision/confusion.png"), help="where to save the confusion matrix PNG"),
    json_out: bool = typer.Option(False, "--json", help="print the metrics as JSON instead of tables"),
    recognizer: Recognizer = typer.Option(Recognizer.SILHOUETTE, help=RECOGNIZER_HELP),
    data: Optional[Path] = typer.Option(None, help="landmarks: the labelled colour photos (same as DIRECTORY; "
                                        "default ../shared/datasets/rgb-hands)"),
) -> None:
    """Per-class precision/recall and the confusion matrix of the classifier on labelled images
    (the model's own labels), and what the reject rule makes of them. With --recognizer
    landmarks: every colour photo through the whole pipeline, the commands per set and per class."""
    if recognizer is Recognizer.LANDMARKS:
        _eval_landmarks(directory or data, weights, png, json_out)
        return
    from hsi.vision.dataset import DatasetError
    from hsi.vision.training.evaluate import evaluate_folder, evaluate_heldout

    clf = _load_classifier(weights)
    try:
        report = evaluate_folder(clf, directory) if directory is not None else evaluate_heldout(clf)
    except (DatasetError, ValueError) as e:
        _fail(str(e))
    from hsi.vision.training.metrics import format_confusion, save_confusion_png
    import numpy as np

    m = np.array(report["confusion"])
    try:
        save_confusion_png(m, png, title=f"{report['source']}  acc {report['accuracy']:.3f}")
    except OSError as e:
        _fail(str(e))
    report["png"] = str(png)
    if json_out:
        typer.echo(json.dumps(report))
        return
    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(title=f"{report['source']}: accuracy {report['accuracy']:.3f} on {report['n']} images")
    for col in ("label", "precision", "recall", "support"):
        t.add_column(col, justify="right" if col != "label" else "left")
    for lab, v in report["per_class"].items():
        t.add_row(lab, f"{v['precision']:.3f}", f"{v['recall']:.3f}", str(v["support"]))
    con.print(t)
    con.print(format_confusion(m), highlight=False)
    con.print(f"with the reject rule: {100 * report['abstained']:.1f} % of frames give no command, "
              f"{100 * report['command_wrong']:.1f} % a wrong one")
    for e in report.get("errors", []):
        typer.echo(f"error: {e}", err=True)
    con.print(f"confusion matrix saved to {png}")
    if report.get("errors"):
        raise typer.Exit(1)


def _eval_landmarks(directory: Optional[Path], weights: Optional[Path], png: Path, json_out: bool) -> None:
    import time

    import numpy as np

    from hsi.vision.training.landmark_data import find_rgb_hands, from_arrays, list_photos, read_hands
    from hsi.vision.training.landmark_train import predict_data, report
    from hsi.vision.training.metrics import format_confusion, save_confusion_png

    rec = _load_recognizer(weights)
    try:
        root = find_rgb_hands(directory)
        photos = list_photos(root)
    except ValueError as e:
        _fail(str(e))
    t0 = time.perf_counter()
    arrays, errors = read_hands(photos, rec.landmarker)
    hands = from_arrays(arrays)
    preds = predict_data(rec.model, hands)
    ms = 1000 * (time.perf_counter() - t0) / max(1, len(hands))
    r = report(preds, hands)
    r.update(source=str(root), weights=str(rec.path), ms_per_photo=round(ms, 1), errors=errors, png=str(png))
    m = np.array(r["confusion"])
    try:
        save_confusion_png(m, png, title=f"{root.name}: commands (rows truth)")
    except OSError as e:
        _fail(str(e))
    if json_out:
        typer.echo(json.dumps(r))
    else:
        from rich.console import Console
        from rich.table import Table

        con = Console()
        pct = lambda v: "-" if v is None else f"{100 * v:.1f}"  # noqa: E731
        t = Table(title=f"{root}: {r['all']['photos']} photos, a hand found in {pct(r['hands_found'])} %, "
                        f"{ms:.0f} ms per photo")
        for col in ("set", "photos", "gestures right %", "None commanded %", "wrong commands %"):
            t.add_column(col, justify="left" if col == "set" else "right")
        for name, s in [*r["per_set"].items(), ("all", r["all"])]:
            t.add_row(name, str(s["photos"]), pct(s["right"]), pct(s["none_commanded"]), pct(s["wrong"]))
        con.print(t)
        t = Table(title="per class (gestures: right %; None: commanded %)")
        for col in ("class", "photos", "%"):
            t.add_column(col, justify="left" if col == "class" else "right")
        for g, v in r["all"]["per_class_right"].items():
            t.add_row(g, str(int((hands.labels == g).sum())), pct(v))
        t.add_row("None", str(r["all"]["none_photos"]), pct(r["all"]["none_commanded"]))
        con.print(t)
        con.print("commands (rows truth, columns commanded):", highlight=False)
        con.print(format_confusion(m), highlight=False)
        con.print(f"confusion matrix saved to {png}")
    for e in errors:
        typer.echo(f"error: {e}", err=True)
    if errors:
        raise typer.Exit(1)


def classify_cmd(
    paths: list[Path] = typer.Argument(..., help="images or folders (recursive, sorted)"),
    weights: Optional[Path] = typer.Option(None, help="weights file (default: shipped)"),
    json_out: bool = typer.Option(False, "--json", help='one JSON object per image: {"path", "gesture", "confidence"}, '
                                  'with landmarks also "raw", "reason", "hand", "handedness", "presence"'),
    recognizer: Recognizer = typer.Option(Recognizer.SILHOUETTE, help=RECOGNIZER_HELP),
) -> None:
    """Name the gesture in each image. Unreadable files: one error line each, exit code 1 at the
    end (2 when no image at all could be read)."""
    from hsi.sources import iter_images, read_image

    landmarks = recognizer is Recognizer.LANDMARKS
    clf = _load_recognizer(weights) if landmarks else _load_classifier(weights)
    files: list[Path] = []
    failures = done = 0
    for p in paths:
        if p.is_dir():
            found = iter_images(p)
            if not found:
                typer.echo(f"error: {p}: no images in folder", err=True)
                failures += 1
            files += found
        else:
            files.append(p)
    for f in files:
        try:
            pred = clf.predict(read_image(f))
        except ValueError as e:
            typer.echo(f"error: {e}", err=True)
            failures += 1
            continue
        if json_out:
            line = {"path": str(f), "gesture": pred.gesture, "confidence": round(pred.confidence, 4)}
            if landmarks:
                hand = clf.last_hand
                line.update(raw=pred.raw, reason=pred.reason, hand=hand is not None,
                            handedness=None if hand is None else ("right" if hand.handedness >= 0.5 else "left"),
                            presence=None if hand is None else round(hand.presence, 4))
            typer.echo(json.dumps(line))
        else:
            typer.echo(f"{f}\t{pred.gesture}\t{pred.confidence:.3f}")
        done += 1
    if failures:
        raise typer.Exit(1 if done else 2)


def _camera_display(save_dir: Optional[Path]):
    """(show callback, where frames are saved or None): a window when OpenCV can open one, else
    the silhouettes are saved; a rich line shows the prompt either way."""
    import os

    import cv2
    from rich.console import Console

    con = Console(stderr=True)
    window = hasattr(cv2, "imshow") and bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    status = {"last": None}

    def show(prompt: str, sil, stage: str) -> None:
        if prompt != status["last"] and (stage != "capture" or prompt.endswith((" 1 frames", "0 frames"))):
            con.print(f"[bold]{prompt}[/bold]" if stage == "countdown" else prompt)
        status["last"] = prompt
        if window and sil is not None:
            cv2.imshow("hsi adapt: your silhouette", sil)
            cv2.waitKey(1)

    return show, (None if window else save_dir)


def adapt_cmd(
    source: str = typer.Argument(..., help="camera:N (interactive), video:FILE (with --labels), folder:DIR or a "
                                 "folder with one subfolder per gesture"),
    out: Path = typer.Option(..., "--out", help="adapted weights file; its manifest is written beside it as FILE.json"),
    labels: Optional[Path] = typer.Option(None, help="video: label file, lines 'START_S END_S LABEL' (seconds, end "
                                          "exclusive, # comments)"),
    weights: Optional[Path] = typer.Option(None, help="base weights (default: $HSI_WEIGHTS or shipped)"),
    gestures: Optional[str] = typer.Option(None, help="camera: gestures to teach, comma-separated (default all six)"),
    seconds: float = typer.Option(3.0, min=0.5, help="camera: seconds of frames per gesture"),
    countdown: float = typer.Option(3.0, min=0.0, help="camera: seconds of countdown before each gesture"),
    save_frames: Optional[Path] = typer.Option(None, help="camera without a display: folder for the captured "
                                               "silhouettes (default: FILE.frames beside --out)"),
    steps: int = typer.Option(300, min=1, help="fine-tuning steps"),
    data: Optional[Path] = typer.Option(None, help="the dataset, for replay and the before/after check on its test "
                                        "blocks (default: $HSI_DATA or ../shared/datasets/silhouettes if present)"),
    threads: int = typer.Option(1, min=1, help="torch threads (one is fastest on a shared 2-core machine)"),
    seed: int = typer.Option(0, help="seed of the split, augmentation and fine-tuning"),
    recognizer: Recognizer = typer.Option(Recognizer.SILHOUETTE, help=RECOGNIZER_HELP + "; landmarks: about 20 "
                                          "frames per gesture are enough, --steps and --data do not apply"),
) -> None:
    """Teach the classifier your hand: a few seconds (about 40 frames) per gesture, any subset of
    the gestures; the others are not forgotten. Writes weights usable with --weights / HSI_WEIGHTS."""
    import torch

    from hsi.config import ConfigError
    from hsi.vision.training.adapt import AdaptConfig, AdaptError, adapt, collect_camera, collect_folder, collect_video

    torch.set_num_threads(threads)
    kind, sep, arg = source.partition(":")
    if not sep and Path(source).is_dir():
        kind, arg = "folder", source
    if labels is not None and kind != "video":
        _fail("--labels goes with a video: source")
    try:
        if kind == "folder":
            user = collect_folder(arg)
        elif kind == "video":
            if labels is None:
                raise AdaptError("a video: source needs --labels FILE (lines 'START_S END_S LABEL')")
            user = collect_video(arg, labels)
        elif kind == "camera":
            from hsi.sources import label_of
            from hsi.sources import open_source

            names = [g.strip() for g in gestures.split(",")] if gestures else list(GESTURES[:-1])
            classes = [label_of(g) for g in names]
            if any(c is None or c == "None" for c in classes):
                raise AdaptError(f"--gestures {gestures!r}: use names among {', '.join(GESTURES[:-1])}")
            show, save_dir = _camera_display(save_frames or out.with_suffix(".frames"))
            with open_source(source) as cam:
                user = collect_camera(iter(cam), classes, seconds=seconds, countdown_s=countdown, show=show,
                                      save_dir=save_dir)
        else:
            raise AdaptError(f"bad source {source!r}: use camera:N, video:FILE --labels FILE, folder:DIR or DIR")
        if recognizer is Recognizer.LANDMARKS:
            from hsi.vision.training.landmark_adapt import LandmarkAdaptConfig, adapt as adapt_landmarks

            manifest = adapt_landmarks(user.by_label, out=out, base_path=weights,
                                       cfg=LandmarkAdaptConfig(seed=seed, threads=threads))
            before, after = manifest["held_out_before"] or {}, manifest["held_out_after"] or {}
            typer.echo(json.dumps({"weights": str(out), "manifest": str(out.with_suffix(".json")),
                                   "seconds": manifest["seconds"], "held_out_before": before.get("right"),
                                   "held_out_after": after.get("right"),
                                   "held_out_none_commanded_before": before.get("none_commanded"),
                                   "held_out_none_commanded_after": after.get("none_commanded")}))
            return
        from rich.progress import Progress

        with Progress(disable=not sys.stderr.isatty(), transient=True) as bar:
            task = bar.add_task("fine-tuning", total=steps)
            manifest = adapt(user, out=out, weights=weights, data_dir=data,
                             cfg=AdaptConfig(steps=steps, seed=seed),
                             progress=lambda i, n, loss: bar.update(task, completed=i))
    except (ConfigError, ValueError, OSError) as e:
        _fail(str(e).splitlines()[0] if str(e) else type(e).__name__)
    h = manifest["held_out_user_frames"]
    subj = manifest["subject_test_blocks"]
    typer.echo(json.dumps({"weights": str(out), "manifest": str(out.with_suffix(".json")),
                           "seconds": manifest["seconds"],
                           "held_out_before": h["before"].get("accuracy"), "held_out_after": h["after"].get("accuracy"),
                           "subject_test_before": (subj["before"] or {}).get("accuracy"),
                           "subject_test_after": (subj["after"] or {}).get("accuracy")}))


def export_cmd(
    weights: Optional[Path] = typer.Option(None, help="torch weights to export (default: $HSI_WEIGHTS or shipped)"),
    out: Optional[Path] = typer.Option(None, "--out", help="the ONNX file (fp32) to write (default: the weights "
                                       "file's name with .onnx: weights/gesture_squeezenet.onnx for the shipped ones)"),
    int8: bool = typer.Option(False, "--int8", help="also write an int8 copy, NAME.int8.onnx (static quantisation "
                              "calibrated on training frames of the people on this machine)"),
) -> None:
    """Export the classifier to ONNX for onnxruntime (a robot's process, no torch): labels, input
    size, preprocessing and reject rule go in the file. Checked against torch before it returns."""
    try:
        from hsi.vision.onnx_export import export_onnx
    except ModuleNotFoundError as e:
        _fail(f"export needs {e.name}, in the optional 'vision' extra: pip install -e '.[vision]'")
    try:
        summary = export_onnx(weights, out, int8=int8)
    except (ValueError, OSError) as e:
        _fail(str(e).splitlines()[0] if str(e) else type(e).__name__)
    typer.echo(json.dumps(summary))


def register(app: typer.Typer) -> None:
    """Add `train`, `eval`, `classify`, `adapt` and `export` to `app`."""
    app.command("train")(train_cmd)
    app.command("eval")(eval_cmd)
    app.command("classify")(classify_cmd)
    app.command("adapt")(adapt_cmd)
    app.command("export")(export_cmd)


def make_app() -> typer.Typer:
    """A stand-alone app with only the vision commands (`python -m hsi.vision.cli`)."""
    app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                      help=f"hsi vision: gesture classifier for {', '.join(GESTURES)}")
    register(app)
    return app


if __name__ == "__main__":
    make_app()()
