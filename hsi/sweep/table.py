"""A sweep's folder: ``sweep.json`` (what the sweep is), ``runs.csv`` (one row per run, appended
as each run ends, so that a sweep interrupted and started again finds what is done).

    folder = SweepFolder(out, columns)     # columns: the varied parameters', then the run's
    done = folder.open(manifest)           # rows already there, by key; refuses another sweep's folder
    folder.append(row)                     # one line, flushed to disk
    folder.close()

A line cut short by a crash (a kill mid-write) is dropped when the folder is opened again, and its
run is run again.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

from hsi.config import ConfigError
from hsi.sweep.worker import COLUMNS, TYPES


def _read(text: str, column: str):
    if column not in TYPES:
        return text  # a varied parameter: as given on the command line
    if text == "":
        return None
    kind = TYPES[column]
    if kind is bool:
        if text not in ("True", "False"):
            raise ValueError(text)
        return text == "True"
    return kind(text)


def key_of(row: dict, names: list[str]) -> tuple[str, ...]:
    """The run's key in the table (`hsi.sweep.grid.RunSpec.key`): its varied values and seed, as text."""
    return (*(str(row[n]) for n in names), str(row["seed"]))


class SweepFolder:
    def __init__(self, out: Path, names: list[str]) -> None:
        self.out = Path(out)
        self.names = names  # the varied parameters, in the --vary order
        self.columns = [*names, *(c for c in COLUMNS if c not in names)]
        self._file = None
        self._writer = None

    @property
    def runs_csv(self) -> Path:
        return self.out / "runs.csv"

    def open(self, manifest: dict) -> dict[tuple[str, ...], dict]:
        """The rows already done (by key), after checking that ``out`` holds this sweep or none;
        `ConfigError` (one line) when it holds another one (another world, base or set of
        varied parameters). More seeds or more values of the same parameters are this sweep, grown."""
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / "sweep.json"
        if path.exists():
            try:
                old = json.loads(path.read_text())
            except ValueError:
                old = None
            same = isinstance(old, dict) and old.get("base") == manifest["base"] and list(old.get("vary", {})) == list(manifest["vary"])
            if not same:
                raise ConfigError(f"--out {self.out} holds another sweep (its sweep.json differs in the world, the base options "
                                  "or the varied parameters); give another --out")
        path.write_text(json.dumps(manifest, indent=2) + "\n")
        done: dict[tuple[str, ...], dict] = {}
        lines: list[str] = []
        if self.runs_csv.exists():
            text = self.runs_csv.read_text()
            if text and not text.endswith("\n"):
                text = text[: text.rfind("\n") + 1]  # the last line was cut mid-write
            reader = csv.DictReader(io.StringIO(text))
            if reader.fieldnames is not None and list(reader.fieldnames) != self.columns:
                raise ConfigError(f"--out {self.out}: runs.csv has other columns than this sweep's; give another --out")
            for raw in reader:
                try:
                    if None in raw or any(raw.get(c) is None for c in self.columns):
                        raise ValueError("a line cut short")
                    row = {c: _read(raw[c], c) for c in self.columns}
                except (ValueError, TypeError):
                    continue  # a line cut short by a crash: run again
                done[key_of(row, self.names)] = row
                lines.append(row)
        # written again whole: the cut lines go, and the file ends with a newline for the appends
        self._file = self.runs_csv.open("w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.columns)
        self._writer.writeheader()
        self._writer.writerows(lines)
        self._flush()
        return done

    def append(self, row: dict) -> None:
        self._writer.writerow({c: row.get(c) for c in self.columns})
        self._flush()

    def _flush(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
