"""The calibration file: JSON, schema-versioned, written atomically, previous one kept.

Layout (schema version 1; docs/calibration.md shows a full example)::

    {
      "format": "sahrs-calibration",
      "schema_version": 1,
      "model": "b_m = b_r - [x1 x2 x3]^T - M b_r; M = [[x4,x7,x8],[x10,x5,x9],[x11,x12,x6]]",
      "kind": "inflight" | "ground" | "identity",
      "created_utc": "2026-12-12T10:00:00Z",
      "parameters": {"x1_bias_x": {"value": ..., "sigma": ..., "unit": "nT"}, ...},
      "params": [12 numbers, x1..x12],
      "covariance": [[12 x 12]],
      "provenance": {"flight": ..., "flight_date": ..., "duration_s": ..., "residuals_after": ...}
    }

``params`` and ``covariance`` are authoritative; ``parameters`` repeats them readably
(with sigma) and must agree. :func:`load_calibration` validates everything and raises
:class:`sahrs.errors.CalibrationError` naming the file and the problem: a corrupt or
implausible file is refused, never silently replaced by "uncalibrated".
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sahrs.calibration.model import (
    N_PARAMS, PARAM_NAMES, PARAM_UNITS, Calibration, physics_problems, plausibility_problems,
)  # fmt: skip
from sahrs.errors import CalibrationError
from sahrs.io.atomic import atomic_write

if TYPE_CHECKING:  # the bounds' fields; validating a file needs no calibration algorithm
    from sahrs.calibration.inflight import CalibrationSettings

__all__ = ["save_calibration", "load_calibration", "calibration_to_dict", "calibration_from_dict",
           "FORMAT", "SCHEMA_VERSION", "MODEL", "previous_path"]

FORMAT = "sahrs-calibration"
SCHEMA_VERSION = 1
MODEL = "b_m = b_r - [x1 x2 x3]^T - M b_r; M = [[x4,x7,x8],[x10,x5,x9],[x11,x12,x6]]"
KINDS = ("inflight", "ground", "identity")


def previous_path(path) -> Path:
    """Where :func:`save_calibration` keeps the file it replaces: ``<path>.prev``."""
    path = Path(path)
    return path.with_name(path.name + ".prev")


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def calibration_to_dict(cal: Calibration, created_utc: str | None = None) -> dict:
    """The JSON document (a dict) of a calibration."""
    p = np.asarray(cal.params, float)
    P = np.asarray(cal.covariance, float)
    sig = np.sqrt(np.clip(np.diag(P), 0, None))
    created = created_utc or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "model": MODEL,
        "kind": cal.kind,
        "created_utc": created,
        "parameters": {
            PARAM_NAMES[k]: {"value": float(p[k]), "sigma": float(sig[k]), "unit": PARAM_UNITS[k]}
            for k in range(N_PARAMS)
        },
        "params": [float(v) for v in p],
        "covariance": [[float(v) for v in row] for row in P],
        "provenance": _jsonable(dict(cal.provenance)),
    }


def _fail(label, msg):
    raise CalibrationError(f"calibration file {label}: {msg}")


def _is_number(v) -> bool:
    """A JSON number: int or float, not a bool, not a numeric string."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numbers(label, name, value, shape) -> np.ndarray:
    """``value`` as a float array of ``shape``, every element a JSON number (exact types)."""
    def walk(v, depth):
        if depth == len(shape):
            if not _is_number(v):
                _fail(label, f"{name} must hold JSON numbers; got {type(v).__name__} {v!r:.40}")
            return
        if not isinstance(v, list):
            _fail(label, f"{name} must be {' x '.join(map(str, shape))} numbers (nested lists); "
                  f"got {type(v).__name__} at depth {depth}")
        if len(v) != shape[depth]:
            _fail(label, f"{name} must be {' x '.join(map(str, shape))} numbers; got {len(v)} at depth {depth}")
        for item in v:
            walk(item, depth + 1)

    walk(value, 0)
    with np.errstate(over="ignore"):
        return np.array(value, dtype=float)


def calibration_from_dict(doc, label: str = "<dict>", settings: CalibrationSettings | None = None) -> Calibration:
    """Validate a JSON document and build the :class:`Calibration`.

    Raises
    ------
    CalibrationError
        Wrong format or schema version, missing or malformed field, non-finite value,
        covariance not symmetric positive semi-definite, parameters implausible.
    """
    if not isinstance(doc, dict):
        _fail(label, "not a JSON object")
    if doc.get("format") != FORMAT:
        _fail(label, f"not a sahrs calibration (format {doc.get('format')!r}, expected {FORMAT!r})")
    ver = doc.get("schema_version")
    if not isinstance(ver, int) or isinstance(ver, bool):
        _fail(label, f"schema_version missing or not an integer ({ver!r})")
    if ver > SCHEMA_VERSION:
        _fail(label, f"schema_version {ver} is newer than this sahrs supports ({SCHEMA_VERSION}); upgrade sahrs")
    if ver < 1:
        _fail(label, f"unknown schema_version {ver}")
    if doc.get("model") != MODEL:
        _fail(label, f"unknown error model {doc.get('model')!r}")
    kind = doc.get("kind")
    if kind not in KINDS:
        _fail(label, f"kind must be one of {', '.join(KINDS)}; got {kind!r}")
    for key in ("params", "covariance"):
        if key not in doc:
            _fail(label, f"missing field {key!r}")
    p = _numbers(label, "params", doc["params"], (N_PARAMS,))
    P = _numbers(label, "covariance", doc["covariance"], (N_PARAMS, N_PARAMS))
    if not np.all(np.isfinite(p)):
        _fail(label, "params contain NaN or infinity")
    if not np.all(np.isfinite(P)):
        _fail(label, "covariance contains NaN or infinity")
    scale = np.sqrt(np.outer(np.abs(np.diag(P)), np.abs(np.diag(P)))) + 1e-300
    if np.max(np.abs(P - P.T) / scale) > 1e-6:
        _fail(label, "covariance is not symmetric")
    if np.any(np.diag(P) < 0):
        _fail(label, "covariance has a negative variance")
    d = np.sqrt(np.diag(P))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(np.outer(d, d) > 0, P / np.outer(d, d), 0.0)
    if np.min(np.linalg.eigvalsh(corr)) < -1e-6:
        _fail(label, "covariance is not positive semi-definite")
    readable = doc.get("parameters")
    if readable is not None:
        if not isinstance(readable, dict):
            _fail(label, "'parameters' must be an object")
        for k, name in enumerate(PARAM_NAMES):
            entry = readable.get(name)
            if not isinstance(entry, dict) or "value" not in entry:
                _fail(label, f"'parameters' lacks {name}")
            v = entry["value"]
            if not _is_number(v):
                _fail(label, f"parameters.{name}.value is not a number ({type(v).__name__} {v!r:.40})")
            v = float(v)
            if not math.isclose(v, p[k], rel_tol=1e-9, abs_tol=1e-12):
                _fail(label, f"parameters.{name}.value ({v}) disagrees with params[{k}] ({p[k]}): file edited inconsistently")
    problems = plausibility_problems(p, settings) + physics_problems(p, P, settings)
    if problems:
        _fail(label, "; ".join(problems))
    prov = doc.get("provenance", {})
    if not isinstance(prov, dict):
        _fail(label, "provenance must be an object")
    prov = dict(prov)
    prov.setdefault("created_utc", doc.get("created_utc"))
    return Calibration(params=p, covariance=P, kind=kind, provenance=prov)


def load_calibration(path, settings: CalibrationSettings | None = None) -> Calibration:
    """Read and validate a calibration file.

    Raises
    ------
    InputError
        The file does not exist or cannot be read.
    CalibrationError
        It is not valid JSON, not a sahrs calibration, or its values are corrupt or
        implausible (see :func:`calibration_from_dict`).
    """
    from sahrs.io.jsonconfig import read_json

    label = str(path)
    doc = read_json(path, "calibration file", invalid=CalibrationError)
    return calibration_from_dict(doc, label, settings)


def save_calibration(path, cal: Calibration, *, keep_previous: bool = True, expected: bytes | None = None,
                     expect_current: bool = False) -> Path | None:
    """Write a calibration file atomically, keeping the one it replaces.

    The new document is validated first (an implausible calibration is never written).
    The store holds an exclusive lock on the folder (:func:`sahrs.io.atomic.locked`), so
    two stores to one file run one after the other. Under the lock, if ``path`` exists
    and ``keep_previous``, its bytes are first copied (atomically) to ``<path>.prev``;
    then the new file replaces ``path`` by rename. A failure at any point leaves
    ``path`` as it was; a writer killed half-way leaves at most a temporary file, which
    the next store removes.

    Parameters
    ----------
    expected, expect_current : bytes or None, bool
        With ``expect_current``, the store happens only if ``path`` still holds
        ``expected`` (None: does not exist), the file the new calibration was computed
        from; otherwise another writer stored meanwhile and :class:`CalibrationError`
        says so (nothing is written: its result and its ``.prev`` stay).

    Returns
    -------
    Path or None
        The kept previous file, or None when there was none.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> save_calibration(folder / "cal.json", Calibration.identity()) is None
    True
    >>> save_calibration(folder / "cal.json", Calibration.identity()).name
    'cal.json.prev'
    >>> load_calibration(folder / "cal.json").kind
    'identity'
    """
    from sahrs.io.atomic import locked

    path = Path(path)
    doc = calibration_to_dict(cal)
    calibration_from_dict(json.loads(json.dumps(doc)), label=f"{path} (about to be written)")
    text = json.dumps(doc, indent=2) + "\n"
    kept = None
    with locked(path):
        current = path.read_bytes() if path.exists() else None
        if expect_current and current != expected:
            raise CalibrationError(
                f"calibration file {path}: another process stored a calibration there while this one "
                "ran; nothing written (run again to calibrate from the new file)"
            )
        if keep_previous and current is not None:
            kept = previous_path(path)
            with atomic_write(kept, "wb") as fh:
                fh.write(current)
        with atomic_write(path, "w") as fh:
            fh.write(text)
    return kept
