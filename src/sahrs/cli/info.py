"""``sahrs info``: versions, optional extras present, geomagnetic model and its span."""

from __future__ import annotations

import platform
import re
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "info",
        help="versions, optional extras installed, geomagnetic model and validity span",
        description="Print the versions of sahrs, Python, numpy and numba, which optional extras are "
        "installed, and the geomagnetic model (name, validity span, coefficient table check).",
    )
    p.set_defaults(func=handler)


def _version(dist: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def extras_status() -> dict[str, list[tuple[str, str | None]]]:
    """Optional extras declared by the installed sahrs: extra -> [(package, version or None)].

    Read from the package metadata (pyproject's optional-dependencies), so the list
    never goes stale. Extras that only group others (``all``, ``dev``'s ``sahrs[...]``)
    list their own direct packages only.
    """
    from importlib import metadata

    try:
        requires = metadata.requires("sahrs") or []
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare tree
        return {}
    extras: dict[str, list[tuple[str, str | None]]] = {}
    for req in requires:
        m = re.search(r"""extra\s*==\s*["']([^"']+)["']""", req)
        if not m:
            continue
        name = re.match(r"[A-Za-z0-9_.\-]+", req.strip()).group(0)
        if name.lower() == "sahrs":
            continue
        extras.setdefault(m.group(1), []).append((name, _version(name)))
    return extras


def handler(args) -> int:
    import numba
    import numpy

    import sahrs
    from sahrs import igrf

    lines = [
        f"sahrs {sahrs.__version__}",
        f"python {platform.python_version()} ({sys.executable})",
        f"numpy {numpy.__version__}",
        f"numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads)",
        "",
        "optional extras:",
    ]
    for extra, pkgs in extras_status().items():
        present = all(v is not None for _, v in pkgs)
        items = ", ".join(f"{p} {v}" if v else f"{p} (missing)" for p, v in pkgs)
        lines.append(f"  {extra:<6} {'yes' if present else 'no ':<4} {items}")
    table = igrf.load_table()  # also verifies the packaged coefficients (sha256)
    lo, hi = igrf.VALID_SPAN
    lines += [
        "",
        f"geomagnetic model: {igrf.MODEL_NAME}, valid {lo:.1f} to {hi:.1f} "
        f"(opt-in extrapolation to {igrf.EXTRAPOLATION_LIMIT:.1f}), degree {igrf.MAX_DEGREE} "
        f"(10 before 2000), epochs {table.epochs[0]:.0f}-{table.epochs[-1]:.0f}",
        f"  coefficient table sha256 {table.sha256} (verified)",
    ]
    print("\n".join(lines))
    return 0
