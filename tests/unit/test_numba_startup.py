"""sahrs._numba: cached sahrs kernels load without numba's registries and without scipy;
compiling afterwards, and other packages' cached kernels, still work as numba makes them.

The first run of the child may compile (an empty cache: numba's compiler then loads its
registries and scipy's BLAS itself); the second loads everything from the cache."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[2] / "src")

_CODE = """
import sys
import numpy as np
from sahrs import igrf
b = igrf.field_ned(0.1, 0.2, 0.0, 2020.0)   # a compiled kernel ran
assert np.all(np.isfinite(b))
print("registries", "numba.np.arraymath" in sys.modules, "scipy", "scipy.linalg" in sys.modules)
import numba
sys.path.insert(0, sys.argv[1])
import other_package  # a cached kernel of another package: numba's own cache load
assert other_package.count(np.array([3, 1, 3, 2, 3])) == 3

@numba.njit
def dot(a, b):
    return np.dot(a, b)

a = np.arange(12.0).reshape(3, 4)
assert np.array_equal(dot(a, a.T), a @ a.T)  # numba imports scipy's BLAS when it compiles this
print("ok")
"""

_OTHER = """
import numba

@numba.njit(cache=True)
def count(values):
    seen = {values[0]: 0}  # a typed dict: hashing, the registries' code
    for v in values:
        seen[v] = seen.get(v, 0) + 1
    best = 0
    for v in seen.values():
        best = max(best, v)
    return best
"""


def _run(tmp_path):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", _CODE, str(tmp_path)], capture_output=True, text=True, env=env,
                         timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    lines = res.stdout.split()
    assert lines[-1] == "ok"
    return lines


def test_cached_kernels_load_light_and_compiling_still_works(tmp_path):
    (tmp_path / "other_package.py").write_text(_OTHER)
    _run(tmp_path)  # fills the caches where they were empty
    lines = _run(tmp_path)  # everything from the caches
    assert lines[:4] == ["registries", "False", "scipy", "False"], "a cached sahrs kernel loaded numba's registries"
