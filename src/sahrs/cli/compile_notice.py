"""A progress line while numba compiles the kernels.

sahrs's kernels are compiled by numba on their first use on a machine and cached on
disk (``__pycache__`` beside the source, or ``NUMBA_CACHE_DIR``); the first run after an
install or an update therefore spends up to a minute compiling before it computes
anything. :class:`CompileNotice` listens to numba's ``numba:compile`` event, which numba
fires only when a kernel is not in its cache, and says so on stderr once per process
("compiling ..."), then, when the command ends, how long the compiling took. A run with
every kernel cached prints nothing.

The line is shown when stderr is a terminal (as progress bars are) or when
``SAHRS_PROGRESS=1``; never with ``--quiet``, nor when ``SAHRS_PROGRESS=0``.
"""

from __future__ import annotations

import os
import sys
import time

__all__ = ["CompileNotice", "install"]

MESSAGE = (
    "sahrs: compiling the numerical kernels for this machine (once after an install or "
    "update, cached for later runs; about a minute) ..."
)


class CompileNotice:
    """numba event listener: one line at the first compile, the total compile time at the end.

    Nested compiles (a kernel compiling the kernels it calls) count once, by their outermost
    event. :func:`install` registers it mixed with ``numba.core.event.Listener`` (whose
    ``notify`` calls :meth:`on_start` and :meth:`on_end`), so that importing this module
    does not import numba.
    """

    def __init__(self, stream=None, clock=time.perf_counter):
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.depth = 0
        self.started = None
        self.seconds = 0.0
        self.announced = False

    # numba.core.event.Listener interface
    def on_start(self, event) -> None:
        if self.depth == 0:
            self.started = self.clock()
            if not self.announced:
                print(MESSAGE, file=self.stream, flush=True)
                self.announced = True
        self.depth += 1

    def on_end(self, event) -> None:
        self.depth = max(self.depth - 1, 0)
        if self.depth == 0 and self.started is not None:
            self.seconds += self.clock() - self.started
            self.started = None

    def summary(self) -> str | None:
        """The closing line, or None when nothing was compiled."""
        if not self.announced:
            return None
        return f"sahrs: kernels compiled in {self.seconds:.0f} s (cached: later runs start at once)"


def wanted(args) -> bool:
    """Whether a command with these parsed arguments shows the compile notice."""
    if getattr(args, "quiet", False) or getattr(args, "no_progress", False):
        return False
    forced = os.environ.get("SAHRS_PROGRESS")
    if forced is not None and forced.strip() != "":
        return forced.strip() not in ("0", "false", "no")
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


def install(args):
    """Register a :class:`CompileNotice` for this command if :func:`wanted`; returns it, or None.

    The caller prints :meth:`CompileNotice.summary` when the command ends and calls
    :func:`remove`.
    """
    if not wanted(args):
        return None
    from numba.core import event

    listener = type("CompileListener", (CompileNotice, event.Listener), {})
    notice = listener()
    event.register("numba:compile", notice)
    return notice


def remove(notice, summary: bool = True) -> None:
    """Unregister a notice returned by :func:`install`; print its summary (if any) when
    ``summary`` (not after an error, whose message stays the last line)."""
    if notice is None:
        return
    from numba.core import event

    event.unregister("numba:compile", notice)
    line = notice.summary() if summary else None
    if line is not None:
        print(line, file=notice.stream, flush=True)
