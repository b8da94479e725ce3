"""numba's CPU target, prepared for loading sahrs's cached kernels without its compiler.

Before its first compile or cache load numba loads all its implementations (the typing
and lowering registries of every numpy and Python feature it supports) once per process:
0.3-0.4 s, a fifth of a warm ``sahrs run`` on an hour of flight, and more than the rest
of the start-up after ``import numba``. One of them (``numba.np.arraymath``) also
imports ``scipy.linalg`` only to learn whether a BLAS is there for ``np.correlate`` and
``np.convolve``.

A kernel loaded from the disk cache needs none of that: its machine code is complete
and calls, besides other cached kernels, only the C helpers numba registers when its
target context is created, its reference-counting runtime (NRT) and, for code that
hashes, the hash secret. So :func:`init_target` makes numba's cache load sahrs's
kernels with exactly those (``rtsys.initialize`` and ``numba.cpython.hashing``) and
leaves the registries to the compiler, which loads them itself before any compile
(``CompilerBase.__init__``; scipy's BLAS with them, a fraction of a second of a compile
that takes tens): a cache miss, and any kernel of another package, go through numba
unchanged. Where numba's cache does not have the expected form (another
numba version), the target is loaded in full, as numba would, still without scipy.
"""

from __future__ import annotations

import sys

__all__ = ["init_target"]

_BLAS_MODULE = "scipy.linalg.cython_blas"
_OWN = __name__.split(".")[0] + "."  # "sahrs.": the package whose kernels load lightly


def init_target() -> None:
    """Prepare numba for loading sahrs's cached kernels (idempotent, cheap once done)."""
    if not _light_cache_load():
        _load_full_target()


def _light_cache_load() -> bool:
    """Make numba's cache load this package's kernels without the registries; False
    where its cache is not of the expected form."""
    try:
        import numba.cpython.hashing  # noqa: F401 - the hash secret's symbols
        from numba.core import caching
        from numba.core.runtime import rtsys
    except ImportError:
        return False
    full = getattr(caching.Cache, "load_overload", None)
    if full is None or not all(hasattr(caching.Cache, a) for a in ("_load_overload", "_guard_against_spurious_io_errors")):
        return False
    if getattr(full, "_sahrs_light", False):
        return True

    def load_overload(self, sig, target_context):
        if not getattr(self._py_func, "__module__", "").startswith(_OWN):
            return full(self, sig, target_context)
        rtsys.initialize(target_context)  # what the cached code calls of numba's runtime
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    load_overload._sahrs_light = True
    load_overload.__doc__ = full.__doc__
    caching.Cache.load_overload = load_overload
    return True


def _load_full_target() -> None:
    """Load numba's CPU target in full now, with ``scipy.linalg`` kept out (sahrs kernels
    call no BLAS; ``np.correlate`` and ``np.convolve`` then use numba's own loop)."""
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
