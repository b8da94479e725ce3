"""sahrs._numba: numba's target is loaded without scipy, and BLAS kernels still work."""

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
assert "scipy.linalg" not in sys.modules, "scipy.linalg imported at start-up"
import numba

@numba.njit
def dot(a, b):
    return np.dot(a, b)

a = np.arange(12.0).reshape(3, 4)
assert np.array_equal(dot(a, a.T), a @ a.T)  # numba imports scipy's BLAS when it compiles this
print("ok")
"""


def test_target_without_scipy_and_blas_kernels_still_compile():
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", _CODE], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"
