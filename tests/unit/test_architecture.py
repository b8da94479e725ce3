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


# ------------------------------------------------------------------ size of the code (AST)

MAX_ESTIMATOR_FUNCTION_LINES = 80
MAX_PARAMETERS = 12  # not counting self / cls
MAX_FILE_LINES = 800
MAX_LONG_FUNCTIONS = 3  # functions over LONG_FUNCTION_LINES in the package
LONG_FUNCTION_LINES = 100
MAX_ESTIMATOR_OFFSET_CONSTANTS = 10
# Known exceptions outside the estimator kernel, named so that the list can only shrink:
# a new function or file over a limit fails, and so does an entry that no longer needs to be here.
KNOWN_MANY_PARAMETERS: set[str] = set()
KNOWN_LONG_FILES: set[str] = set()
KNOWN_LONG_FUNCTIONS: set[str] = set()


def _functions():
    """(where, lines, parameters) of every function of the package, ``where`` = path:name."""
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
                n = len(names) - (names[:1] in (["self"], ["cls"])) + (a.vararg is not None) + (a.kwarg is not None)
                yield f"{rel}:{node.name}", node.end_lineno - node.lineno + 1, n


def test_estimator_functions_are_short():
    long = {w: n for w, n, _ in _functions() if w.startswith("estimator/") and n > MAX_ESTIMATOR_FUNCTION_LINES}
    assert not long, f"functions over {MAX_ESTIMATOR_FUNCTION_LINES} lines under estimator/: {long}"


def test_parameter_count():
    many = {w: p for w, _, p in _functions() if p > MAX_PARAMETERS}
    assert set(many) <= KNOWN_MANY_PARAMETERS, f"over {MAX_PARAMETERS} parameters: {set(many) - KNOWN_MANY_PARAMETERS}"
    assert set(many) == KNOWN_MANY_PARAMETERS, f"fixed, remove from the list: {KNOWN_MANY_PARAMETERS - set(many)}"
    assert not any(w.startswith(("estimator/", "kalman", "rotation", "propagation")) for w in many)


def test_file_length():
    long = {p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py")
            if len(p.read_text(encoding="utf-8").splitlines()) > MAX_FILE_LINES}  # fmt: skip
    assert long <= KNOWN_LONG_FILES, f"files over {MAX_FILE_LINES} lines: {long - KNOWN_LONG_FILES}"
    assert long == KNOWN_LONG_FILES, f"fixed, remove from the list: {KNOWN_LONG_FILES - long}"
    assert not any(p.startswith("estimator/") for p in long)


def test_long_functions():
    long = {w for w, n, _ in _functions() if n > LONG_FUNCTION_LINES}
    assert long <= KNOWN_LONG_FUNCTIONS, f"functions over {LONG_FUNCTION_LINES} lines: {long - KNOWN_LONG_FUNCTIONS}"
    assert long == KNOWN_LONG_FUNCTIONS, f"fixed, remove from the list: {KNOWN_LONG_FUNCTIONS - long}"
    assert len(long) <= MAX_LONG_FUNCTIONS, f"more than {MAX_LONG_FUNCTIONS} functions over {LONG_FUNCTION_LINES} lines"


def test_estimator_has_no_integer_offset_constants():
    """The kernel's memory is named records (sahrs.estimator.state), not offsets into flat
    vectors: the module-level integer constants under estimator/ that index something
    (every one but the status codes ``ST_*`` and integrity bits ``IF_*``, values of ``Status``
    and ``Integrity``, and the sizes ``N_*``)
    are few: the error-state slices' starts and the measurement-group columns."""
    found = []
    for path in sorted((SRC / "estimator").rglob("*.py")):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.Assign) and isinstance(node.value, (ast.Constant, ast.BinOp)):
                try:
                    value = ast.literal_eval(node.value)
                except ValueError:
                    continue
                if isinstance(value, int) and not isinstance(value, bool):
                    found += [f"{path.name}:{t.id}" for t in node.targets
                              if isinstance(t, ast.Name) and not t.id.startswith(("ST_", "IF_", "N_"))]  # fmt: skip
    assert len(found) <= MAX_ESTIMATOR_OFFSET_CONSTANTS, found
