"""Gesture grammars by name (``configs/grammars/<name>.toml``) or path, parsed by `hsi.grammar_file`."""

from __future__ import annotations

import functools
import json
from pathlib import Path

from hsi import grammar_file
from hsi.config.files import ConfigError, config_file, read_toml
from hsi.grammar_file import Grammar


def grammar_path(name_or_path: str | Path | None = None) -> Path:
    """The file of a grammar given by name (``configs/grammars/<name>.toml``) or by path; None: the paper's."""
    return config_file("grammars", "paper" if name_or_path is None else name_or_path, "grammar")


@functools.lru_cache(maxsize=16)
def _grammar_of(where: str, content: str) -> Grammar:
    try:
        return grammar_file.parse(json.loads(content), where)
    except grammar_file.GrammarError as e:
        raise ConfigError(str(e)) from None


def load_grammar(name_or_path: str | Path | None = None) -> Grammar:
    """The gesture grammar of a file (`hsi.grammar_file`), by name or path; None: the paper's,
    ``configs/grammars/paper.toml``, every robot's default. `ConfigError`, one line, for a bad one."""
    path = grammar_path(name_or_path)
    return _grammar_of(str(path), json.dumps(read_toml(path), sort_keys=True, default=str))  # (parsed once per content)
