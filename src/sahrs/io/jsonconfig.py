"""JSON configuration files -> frozen dataclasses, with one-line errors naming the key.

The one reader behind every configuration file sahrs takes (sensor models, estimator
settings, fault injection): a file is a JSON object whose keys are the dataclass'
field names; keys not given keep the base's (or the default) value, keys starting
with ``_`` are comments, a field that is itself a dataclass is a nested object
(``{"gyro": {"noise_deg_s": 0.02}}``). Unknown keys, wrong types (text for a number,
``3.0`` for an integer, ``1`` for a boolean, ``null`` for a required value, NaN) and the
dataclass' own range checks (``ValueError`` in ``__post_init__``) raise
:class:`sahrs.errors.InputError` naming the file and the key.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Noise:
...     sigma: float = 1.0
...     samples: int = 3
>>> dataclass_from_dict(Noise, {"sigma": 2, "_comment": "doubled"}, "noise.json")
Noise(sigma=2.0, samples=3)
>>> dataclass_from_dict(Noise, {"sigmas": 2}, "noise.json")
Traceback (most recent call last):
...
sahrs.errors.InputError: noise.json: unknown key 'sigmas'; known keys: sigma, samples
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import types
import typing
from pathlib import Path

from sahrs.errors import InputError

__all__ = ["read_json", "dataclass_from_dict", "MAX_LISTED_KEYS"]

MAX_LISTED_KEYS = 16
"""Classes with more fields than this get "did you mean ..." instead of the list of keys."""


def read_json(path, what: str, *, invalid: type = InputError):
    """Parse the JSON file ``path``; ``what`` names it in messages (``"sensor config"``).

    Parameters
    ----------
    path : str or Path
    what : str
    invalid : type
        The :class:`sahrs.errors.SahrsError` subclass raised when the text is not valid
        JSON (e.g. :class:`sahrs.errors.CalibrationError` for a corrupt calibration file).

    Raises
    ------
    sahrs.errors.InputError
        ``<what> <path>: no such file``, ``... is a folder, not a file``, ``... cannot read
        (<reason>)`` (:func:`sahrs.io.inputs.read_input`) or ``... not UTF-8 text``.
    invalid
        ``<what> <path>: not valid JSON (line N, column M: <reason>)``.
    """
    from sahrs.io.inputs import read_input

    path = Path(path)
    try:
        text = read_input(path, what).decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{what} {path}: not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise invalid(f"{what} {path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise invalid(f"{what} {path}: JSON nested too deeply to read (no sahrs file nests more than a few levels)") from None


def _unknown_key(source: str, key: str, prefix: str, names: list[str]) -> InputError:
    qualified = f"{prefix}{key}"
    if len(names) <= MAX_LISTED_KEYS:
        of = f" of '{prefix[:-1]}'" if prefix else ""
        return InputError(f"{source}: unknown key {qualified!r}; known keys{of}: {', '.join(names)}")
    close = difflib.get_close_matches(key, names, n=3, cutoff=0.6)
    hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
    return InputError(f"{source}: unknown key {qualified!r}{hint}")


def _value(where: str, typ, value):
    """``value`` checked against the (resolved) annotation ``typ``."""
    if typing.get_origin(typ) in (typing.Union, types.UnionType):
        options = typing.get_args(typ)
    else:
        options = (typ,)
    optional = type(None) in options
    kinds = [t for t in options if t is not type(None)]
    if value is None:
        if optional:
            return None
        raise InputError(f"{where}: must not be null")
    kind = kinds[0] if len(kinds) == 1 else None
    if kind is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where}: must be true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where}: must be an integer, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{where}: must be a number, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise InputError(f"{where}: must be text, got {value!r}")
        return value
    return value  # other types: left to the dataclass' own checks


def dataclass_from_dict(cls, data, source: str, *, base=None, prefix: str = ""):
    """An instance of the dataclass ``cls`` from a JSON object, every key checked.

    Parameters
    ----------
    cls : dataclass type
        Field annotations ``bool``, ``int``, ``float``, ``str`` (optionally ``| None``) are
        type-checked; a field whose type is a dataclass takes a nested object (built
        recursively on the base's value); other annotations are passed through to the
        dataclass' own checks.
    data : object
        The parsed JSON value (must be a dict).
    source : str
        What is read, for messages (``"sensor config s.json"``).
    base : instance of ``cls``, optional
        Values of the keys not given (default: the dataclass defaults; then every field
        without a default is a required key).
    prefix : str
        Path of this object in the file (``"gyro."``), for messages.

    Returns
    -------
    instance of ``cls``

    Raises
    ------
    sahrs.errors.InputError
        Not an object, unknown key, missing required key, wrong type, or a value the
        dataclass refuses (its ``ValueError`` message, after ``source``).
    """
    where_self = f"{source}: '{prefix[:-1]}'" if prefix else source
    if not isinstance(data, dict):
        raise InputError(f"{where_self} must be a JSON object")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    for key in data:
        if not isinstance(key, str) or (key not in fields and not key.startswith("_")):
            raise _unknown_key(source, str(key), prefix, list(fields))
    if base is None:
        missing = [
            n for n, f in fields.items()
            if n not in data and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ]
        if missing:
            raise InputError(f"{source}: missing key {prefix + missing[0]!r}")
    values = {}
    for key, value in data.items():
        if key.startswith("_"):
            continue
        typ = hints.get(key)
        where = f"{source}: '{prefix}{key}'"
        if isinstance(typ, type) and dataclasses.is_dataclass(typ):
            sub_base = getattr(base, key) if base is not None else None
            values[key] = dataclass_from_dict(typ, value, source, base=sub_base, prefix=f"{prefix}{key}.")
        else:
            values[key] = _value(where, typ, value)
    try:
        return dataclasses.replace(base, **values) if base is not None else cls(**values)
    except (ValueError, TypeError) as exc:  # the dataclass' own checks (InputError is a ValueError)
        raise InputError(f"{source}: {exc}") from None
