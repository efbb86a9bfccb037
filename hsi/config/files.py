"""Config files: where they live, how they are read, how a model is made of one. Every mistake
is a `ConfigError` with a one-line message naming the file.

A config is given by name (``configs/<kind>/<name>.toml``: a world, a robot profile, a grammar)
or by path (anything ending in ``.toml``): `config_file` resolves both, for every kind.
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, ValidationError

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = Path(os.environ.get("HSI_CONFIGS", REPO_ROOT / "configs"))

M = TypeVar("M", bound=BaseModel)


class ConfigError(ValueError):
    """Bad user input: a missing file, a malformed TOML or an invalid value (one-line message)."""


def config_names(kind: str) -> list[str]:
    """The names of ``configs/<kind>/*.toml`` (``worlds``, ``robots``, ``grammars``), sorted."""
    return sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.toml"))


def config_file(kind: str, name_or_path: str | Path, noun: str) -> Path:
    """The file of a config of ``kind`` given by name (``configs/<kind>/<name>.toml``) or by path
    (ending in ``.toml``, not checked here: reading it says what is wrong). An unknown name is a
    `ConfigError` listing the known ones, calling the config a ``noun`` (``world``, ``robot profile``)."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        return path
    path = CONFIG_DIR / kind / f"{name_or_path}.toml"
    if not path.exists():
        raise ConfigError(f"unknown {noun} {str(name_or_path)!r}; known: {', '.join(config_names(kind))}")
    return path


def read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: not UTF-8 (byte {e.start})") from None
    except OSError as e:  # a folder, no permission...
        raise ConfigError(f"{path}: cannot read: {e.strerror or e}") from None


def one_line(e: ValidationError, where: str, prefix: str = "") -> ConfigError:
    err = e.errors()[0]
    loc = prefix + ".".join(str(p) for p in err["loc"]) or "(top level)"
    more = f" (and {e.error_count() - 1} more)" if e.error_count() > 1 else ""
    return ConfigError(f"{where}: {loc}: {err['msg']}{more}")


def bad_number(data: object, loc: tuple = (), *, limit: float | None = 1e9) -> tuple[str, float] | None:
    """The dotted field and value of the first number in ``data`` (a model's dump) that is not
    finite or, with ``limit``, is non-zero and outside ``[1/limit, limit]`` in magnitude (a
    metre, second or gain of 1e-300 or 1e300 is a typo, and breaks the physics); else None."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, (list, tuple)):
        items = enumerate(data)
    else:
        if isinstance(data, float) and (not math.isfinite(data) or limit is not None and data != 0 and not 1 / limit <= abs(data) <= limit):
            return ".".join(map(str, loc)), data
        return None
    for k, v in items:
        if (found := bad_number(v, (*loc, k), limit=limit)) is not None:
            return found
    return None


def check_numbers(cfg: BaseModel, where: str, prefix: str = "") -> None:
    if (found := bad_number(cfg.model_dump())) is not None:
        field, value = found
        raise ConfigError(f"{where}: {prefix}{field}: {value!r} is not a usable number (finite, and 0 or between 1e-9 and 1e9 in magnitude)")


def validated(model: type[M], data: dict, where: str, prefix: str = "") -> M:
    """``data`` as a ``model``, every number in it usable (`bad_number`); else one line naming
    ``where`` (the file) and the field (under ``prefix``, for a table read apart)."""
    try:
        cfg = model.model_validate(data)
    except ValidationError as e:
        raise one_line(e, where, prefix) from None
    check_numbers(cfg, where, prefix)
    return cfg
