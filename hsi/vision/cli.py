"""Vision commands for the `hsi` typer app: `train`, `eval`, `classify`.

`register(app)` adds them. The commands only parse arguments and call library functions; every
user error (missing folder, unreadable file, bad weights) ends in one line on stderr and a
non-zero exit code, never a traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from hsi import GESTURES


def _fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def _load_classifier(weights: Optional[Path]):
    from hsi.vision.classifier import GestureClassifier

    try:
        return GestureClassifier.load(weights)
    except ValueError as e:
        _fail(str(e))


def train_cmd(
    preset: str = typer.Option("fast", help="training preset: fast (shipped default), paper, squeezenet11, no-user-augment, no-render"),
    data: Optional[Path] = typer.Option(None, help="dataset folder (default: $HSI_DATA or ../shared/datasets/silhouettes)"),
    out: Path = typer.Option(Path("weights"), help="folder for the weights file and manifest.json"),
    epochs: Optional[int] = typer.Option(None, min=1, help="override the preset's epoch count"),
    seed: Optional[int] = typer.Option(None, help="override the preset's seed"),
    threads: Optional[int] = typer.Option(None, min=1, help="torch threads (preset default: 1)"),
) -> None:
    """Train the gesture classifier (seeded, reproducible) and write weights + manifest."""
    from hsi.vision.config import TrainConfig
    from hsi.vision.dataset import DatasetError
    from hsi.vision.training.train import train

    try:
        cfg = TrainConfig.preset(preset)
        update = {k: v for k, v in {"epochs": epochs, "seed": seed, "threads": threads}.items() if v is not None}
        cfg = cfg.model_copy(update=update)
        result = train(cfg, data_dir=data, out=out, progress=sys.stderr.isatty())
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
) -> None:
    """Per-class precision/recall and the confusion matrix of the classifier on labelled images."""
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
    for e in report.get("errors", []):
        typer.echo(f"error: {e}", err=True)
    con.print(f"confusion matrix saved to {png}")
    if report.get("errors"):
        raise typer.Exit(1)


def classify_cmd(
    paths: list[Path] = typer.Argument(..., help="images or folders (recursive, sorted)"),
    weights: Optional[Path] = typer.Option(None, help="weights file (default: shipped)"),
    json_out: bool = typer.Option(False, "--json", help='one JSON object per image: {"path", "gesture", "confidence"}'),
) -> None:
    """Name the gesture in each image. Unreadable files: one error line each, exit code 1 at the end."""
    from hsi.vision.dataset import iter_images, read_image

    clf = _load_classifier(weights)
    files: list[Path] = []
    failures = 0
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
            typer.echo(json.dumps({"path": str(f), "gesture": pred.gesture, "confidence": round(pred.confidence, 4)}))
        else:
            typer.echo(f"{f}\t{pred.gesture}\t{pred.confidence:.3f}")
    if failures:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add `train`, `eval` and `classify` to `app`."""
    app.command("train")(train_cmd)
    app.command("eval")(eval_cmd)
    app.command("classify")(classify_cmd)


def make_app() -> typer.Typer:
    """A stand-alone app with only the vision commands (`python -m hsi.vision.cli`)."""
    app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                      help=f"hsi vision: gesture classifier for {', '.join(GESTURES)}")
    register(app)
    return app


if __name__ == "__main__":
    make_app()()
