"""The arrows point one way: the core imports no I/O, CLI, simulation or evaluation.

Every module of the package is parsed (not imported); each ``import`` and
``from ... import`` is resolved, also inside functions (lazy imports count too).
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "sahrs"
CORE = ("rotation", "kalman", "data", "errors", "validation", "igrf", "propagation", "estimator", "calibration", "monitor")
NOT_FOR_CORE = ("sahrs.io", "sahrs.cli", "sahrs.bench", "sahrs.evaluation")
ALLOWED_THIRD_PARTY_IN_CORE = {"numpy", "numba", "scipy"}


def _modules():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).with_suffix("")
        parts = ("sahrs",) + tuple(p for p in rel.parts if p != "__init__")
        yield path, ".".join(parts)


def _imports(path, modname):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = modname if path.name == "__init__.py" else modname.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                yield ".".join(base + ([node.module] if node.module else []))
            else:
                yield node.module


def _is_core(modname):
    parts = modname.split(".")
    return len(parts) >= 2 and parts[1] in CORE


CORE_MODULES = [(p, m) for p, m in _modules() if _is_core(m)]


@pytest.mark.parametrize("path,modname", CORE_MODULES, ids=[m for _, m in CORE_MODULES])
def test_core_imports_no_io_cli_bench(path, modname):
    for name in _imports(path, modname):
        assert not any(name == bad or name.startswith(bad + ".") for bad in NOT_FOR_CORE), (
            f"{modname} imports {name}: the core must not depend on I/O, CLI, simulation or evaluation"
        )
        top = name.split(".")[0]
        if top != "sahrs":
            import sys

            stdlib = top in sys.stdlib_module_names or top == "__future__"
            assert stdlib or top in ALLOWED_THIRD_PARTY_IN_CORE, f"{modname} imports third-party {name}"


def test_estimator_never_names_ins_data():
    """The estimator's code never touches INS data (structural independence, paper §2)."""
    for path in (SRC / "estimator").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        for word in ("InsData", ".ins", "ins_roll", "ins_pitch", "ins_heading", "ins_valid"):
            assert word not in text, f"{path.name} mentions {word!r}"
    prop = SRC / "propagation.py"
    if prop.exists():
        assert "InsData" not in prop.read_text(encoding="utf-8")


def test_core_list_is_complete():
    top_level = {p.stem if p.is_file() else p.name for p in SRC.iterdir() if not p.name.startswith("_")}
    top_level = {n for n in top_level if n not in ("py",)}
    known = set(CORE) | {"io", "cli", "bench", "evaluation"}
    unknown = {n for n in top_level if n not in known and not n.endswith(".typed")}
    assert not unknown, f"classify these modules as core or edge in this test: {unknown}"
