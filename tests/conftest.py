"""Shared test fixtures: where the read-only shared data lives, seeded RNGs, units."""

from __future__ import annotations

import ast
import hashlib
import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def numba_cache_dir(src: Path = REPO / "src" / "sahrs") -> Path:
    """A numba cache folder keyed by the source of every compiled module and of every
    package module they import (transitively).

    numba checks a cached kernel only against its own file: after an edit in a module it
    imports (a compiled callee, a record dtype, a constant) the cache is stale and the old
    machine code runs. With the key, any such edit selects a new, empty folder.
    """
    files = {p.relative_to(src.parent).with_suffix("").as_posix().replace("/", "."): p for p in src.rglob("*.py")}
    files = {k.removesuffix(".__init__"): v for k, v in files.items()}

    def deps(name):
        for node in ast.walk(ast.parse(files[name].read_text(encoding="utf-8"))):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                mods = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            yield from (m for m in mods if m in files)

    todo = [n for n, p in files.items() if "numba" in p.read_text(encoding="utf-8")]
    seen = set()
    while todo:
        n = todo.pop()
        if n not in seen:
            seen.add(n)
            todo.extend(deps(n))
    h = hashlib.sha256()
    for n in sorted(seen):
        h.update(n.encode() + b"\0" + files[n].read_bytes())
    return REPO / ".numba_cache" / h.hexdigest()[:16]


# Before numba is imported: compiled kernels are cached under the source's key (set
# NUMBA_CACHE_DIR yourself to choose another folder).
os.environ.setdefault("NUMBA_CACHE_DIR", str(numba_cache_dir()))

import numpy as np  # noqa: E402
import pytest  # noqa: E402
SHARED = Path(os.environ.get("SAHRS_SHARED", REPO.parent / "shared"))
FLIGHTLOGS = SHARED / "flightlogs"

# Physical units for tolerances: ``assert err < 0.1 * deg``.
deg = np.pi / 180.0
nT = 1.0


@pytest.fixture
def rng():
    """A seeded generator: every test that draws random numbers is reproducible."""
    return np.random.default_rng(20261212)


@pytest.fixture
def flightlogs():
    """Folder of the real flight logs; skips (saying why) where it is absent."""
    if not FLIGHTLOGS.is_dir():
        pytest.skip(f"real flight logs not found at {FLIGHTLOGS} (set SAHRS_SHARED)")
    return FLIGHTLOGS


_FLIGHTS: dict = {}


def simulated_flight(scenario: str, seed: int, **options):
    """A simulated flight (``sahrs.bench.simulate``), memoized for the whole test session.

    Many tests judge the same flights; simulating each (scenario, seed, options) once
    keeps CI short. The returned FlightRecord is frozen (read-only dataclasses); do not
    modify its arrays.
    """
    key = (scenario, seed, tuple(sorted(options.items())))
    if key not in _FLIGHTS:
        from sahrs.bench import simulate

        _FLIGHTS[key] = simulate(scenario, seed, **options)
    return _FLIGHTS[key]


if __name__ == "__main__":  # NUMBA_CACHE_DIR=$(python tests/conftest.py) python -m sahrs ...
    print(numba_cache_dir())
