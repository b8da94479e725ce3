"""numba's CPU target, initialised without importing scipy.

At its first compile or cache load numba loads all its implementations once per
process; one of them (``numba.np.arraymath``) imports ``scipy.linalg`` only to learn
whether a BLAS is there for ``np.correlate`` and ``np.convolve`` (about 0.4 s, as much
as the rest of the loading). sahrs kernels call neither, nor any BLAS, so
:func:`init_target` loads the target while that one import fails: those two functions
then use numba's own loop. A kernel that does call a BLAS (``np.dot``, ``@``) still
gets scipy's, which numba imports when it compiles that kernel.
"""

from __future__ import annotations

import sys

__all__ = ["init_target"]

_BLAS_MODULE = "scipy.linalg.cython_blas"


def init_target() -> None:
    """Load numba's CPU target now, without scipy (idempotent, cheap once done)."""
    if "numba.np.arraymath" in sys.modules:
        return
    block = _BLAS_MODULE not in sys.modules
    if block:
        sys.modules[_BLAS_MODULE] = None  # ``import`` raises ImportError
    try:
        from numba.core.registry import cpu_target

        cpu_target.typing_context.refresh()
        cpu_target.target_context.refresh()
    finally:
        if block and sys.modules.get(_BLAS_MODULE, 0) is None:
            del sys.modules[_BLAS_MODULE]
