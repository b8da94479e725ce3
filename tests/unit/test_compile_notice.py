"""The compile notice: one line when numba compiles a kernel not in its cache, none otherwise."""

import io
import types

import numba
import pytest

from sahrs.cli import compile_notice


def _listener(stream):
    from numba.core import event

    cls = type("CompileListener", (compile_notice.CompileNotice, event.Listener), {})
    return cls(stream=stream)


def test_a_compile_is_announced_once_and_timed():
    from numba.core import event

    stream = io.StringIO()
    notice = _listener(stream)

    @numba.njit(cache=False)
    def inner(x):
        return x + 1.0

    @numba.njit(cache=False)
    def outer(x):
        return inner(x) * 2.0

    event.register("numba:compile", notice)
    try:
        assert outer(1.0) == 4.0
        assert outer(2.0) == 6.0  # compiled already: no event
    finally:
        event.unregister("numba:compile", notice)
    lines = stream.getvalue().splitlines()
    assert lines == [compile_notice.MESSAGE]
    assert notice.depth == 0
    assert notice.seconds > 0.0
    assert notice.summary().startswith("sahrs: kernels compiled in ")


def test_nothing_compiled_prints_nothing():
    notice = compile_notice.CompileNotice(stream=io.StringIO())
    assert notice.summary() is None


@pytest.mark.parametrize(
    "args, env, tty, shown",
    [
        ({}, None, True, True),
        ({}, None, False, False),
        ({"quiet": True}, None, True, False),
        ({"no_progress": True}, "1", True, False),
        ({}, "1", False, True),
        ({}, "0", True, False),
    ],
)
def test_shown_on_a_terminal_unless_quiet(monkeypatch, args, env, tty, shown):
    if env is None:
        monkeypatch.delenv("SAHRS_PROGRESS", raising=False)
    else:
        monkeypatch.setenv("SAHRS_PROGRESS", env)
    monkeypatch.setattr(compile_notice.sys, "stderr", types.SimpleNamespace(isatty=lambda: tty))
    assert compile_notice.wanted(types.SimpleNamespace(**args)) is shown
