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

from sahrs.estimator import Settings
from sahrs.io.atomic import atomic_write
from sahrs.io.jsonconfig import dataclass_from_dict, read_json

__all__ = ["load_settings", "save_settings", "settings_from_dict", "settings_to_dict"]


def settings_to_dict(settings: Settings) -> dict:
    """All fields of ``settings`` as a JSON-able dict."""
    return dataclasses.asdict(settings)


def settings_from_dict(data, source: str = "settings") -> Settings:
    """Settings from a dict of field values (missing fields: defaults)."""
    return dataclass_from_dict(Settings, data, source)


def load_settings(path) -> Settings:
    """Read a settings JSON file (see the module docstring)."""
    return settings_from_dict(read_json(path, "settings file"), source=f"settings file {path}")


def save_settings(path, settings: Settings) -> None:
    """Write all fields of ``settings`` as JSON (atomic)."""
    with atomic_write(path) as fh:
        json.dump(settings_to_dict(settings), fh, indent=2)
        fh.write("\n")
