"""Estimator settings files: JSON objects of :class:`sahrs.estimator.Settings` fields.

A settings file lists only the fields to change; the others keep their defaults::

    {
      "gyro_bias_sigma_deg_s": 1.0,
      "roll_beta_max_deg": 1.5,
      "chi2_mag": 25.0
    }

Field names carry their unit (``_deg``, ``_deg_s``, ``_nT``, ``_g``, ``_s``); the meaning of
each is documented in :class:`sahrs.estimator.Settings` and ``docs/estimator.md``. A key
starting with ``_`` (e.g. ``"_comment"``) is ignored. Unknown keys, wrong types and
out-of-range values raise :class:`sahrs.errors.InputError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from sahrs.errors import InputError
from sahrs.estimator import Settings
from sahrs.io.atomic import atomic_write

__all__ = ["load_settings", "save_settings", "settings_from_dict", "settings_to_dict"]


def settings_to_dict(settings: Settings) -> dict:
    """All fields of ``settings`` as a JSON-able dict."""
    return dataclasses.asdict(settings)


def settings_from_dict(data, source: str = "settings") -> Settings:
    """Settings from a dict of field values (missing fields: defaults)."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: must be a JSON object of setting names and values")
    fields = {f.name: f for f in dataclasses.fields(Settings)}
    values = {}
    for key, value in data.items():
        if key.startswith("_"):
            continue
        if key not in fields:
            close = [n for n in fields if n.split("_")[0] == key.split("_")[0]]
            hint = f" (did you mean {', '.join(close[:3])}?)" if close else ""
            raise InputError(f"{source}: unknown setting {key!r}{hint}")
        default = getattr(Settings(), key)
        if isinstance(default, str):
            if not isinstance(value, str):
                raise InputError(f"{source}: setting {key!r} must be text, got {value!r}")
        elif isinstance(default, int) and not isinstance(default, bool) and fields[key].type in ("int", int):
            if isinstance(value, bool) or not isinstance(value, int):
                raise InputError(f"{source}: setting {key!r} must be an integer, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{source}: setting {key!r} must be a number, got {value!r}")
        else:
            value = float(value)
        values[key] = value
    try:
        return Settings(**values)
    except ValueError as exc:
        raise InputError(f"{source}: {exc}") from None


def load_settings(path) -> Settings:
    """Read a settings JSON file (see the module docstring)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"settings file not found: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read settings file {path}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"settings file {path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    return settings_from_dict(data, source=f"settings file {path}")


def save_settings(path, settings: Settings) -> None:
    """Write all fields of ``settings`` as JSON (atomic)."""
    with atomic_write(path) as fh:
        json.dump(settings_to_dict(settings), fh, indent=2)
        fh.write("\n")
