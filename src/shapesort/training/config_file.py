"""Reading a training config from a file: a run's own ``config.json``, or one written by hand
(JSON, or TOML on Python 3.11 and later), with the same checks and one-line errors as the flags."""

from __future__ import annotations

import json
import sys
from dataclasses import fields
from pathlib import Path
from typing import Any

from shapesort.errors import ConfigError
from shapesort.training.config import BEFORE_THE_FIELD, TrainConfig
from shapesort.training.options import check_value


def load_config_file(path: Path) -> dict[str, Any]:
    """Checked fields from a JSON (or TOML) config, such as the ``config.json`` every run writes."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) else "not a text file"
        raise ConfigError(f"--config {path}: cannot read it ({reason or err})") from None
    try:
        if path.suffix.lower() == ".toml":
            data = _read_toml(text)
        else:
            data = json.loads(text)
    except (ValueError, ImportError) as err:
        raise ConfigError(f"--config {path}: not valid {path.suffix.lstrip('.') or 'JSON'} ({err})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--config {path}: expected an object of config fields")
    if data.pop("shapesort_version", None) is not None:  # a run's own config.json holds every field,
        data = {**BEFORE_THE_FIELD, **data}  # so one it lacks predates that field
    by_name = {f.name: f for f in fields(TrainConfig)}
    unknown = sorted(set(data) - set(by_name))
    if unknown:
        raise ConfigError(f"--config {path}: unknown field(s) {', '.join(unknown)}")
    # TOML has no null, and JSON users write what the flag takes: the string "none" is None where
    # the flag accepts none
    data = {k: None if _is_none_word(v) and by_name[k].metadata["optional"] else v for k, v in data.items()}
    try:
        return {name: check_value(by_name[name], value) for name, value in data.items()}
    except ConfigError as err:
        hint = ' (in a file, none is the string "none")' if "or none" in str(err) else ""
        raise ConfigError(f"--config {path}: {err}{hint}") from None


def _is_none_word(value: Any) -> bool:
    return isinstance(value, str) and value.strip().lower() == "none"


def _read_toml(text: str) -> Any:
    if sys.version_info >= (3, 11):
        import tomllib

        return tomllib.loads(text)
    raise ImportError("reading TOML needs Python 3.11 or later; use a JSON file")
