"""Documentation that runs: docstring examples, README commands and links, docs files."""

import doctest
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import sahrs

REPO = Path(__file__).resolve().parents[2]


def _all_modules():
    names = []
    for info in pkgutil.walk_packages(sahrs.__path__, "sahrs."):
        if ".cli." in info.name or info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize("modname", _all_modules())
def test_docstring_examples_run(modname):
    try:
        module = importlib.import_module(modname)
    except ImportError as exc:  # an optional extra that is not installed
        pytest.skip(f"{modname} needs an optional dependency: {exc}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} docstring example(s) failed in {modname}"


def test_readme_has_the_two_commands_and_ci_runs_the_test_one():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```bash\n(.*?)```", readme, flags=re.S)
    commands = [line for b in blocks for line in b.splitlines() if line and not line.startswith("#")]
    demo = [c for c in commands if "sahrs demo" in c]
    test = [c for c in commands if "pytest" in c and "pip install" in c]
    assert len(demo) == 1 and "pip install" in demo[0]
    assert len(test) == 1
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert test[0].replace("python3", "python") in ci.replace("python3", "python")


def test_docs_links_resolve():
    for md in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        text = md.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)#]+?\.md)\)", text):
            assert (md.parent / target).exists(), f"{md.name} links to missing {target}"


def test_docs_name_only_files_that_exist():
    """Every ``name.md`` a document mentions exists (links or plain mentions)."""
    elsewhere = {"SOURCES.md"}  # in the shared flight-log folder, not in this repository
    for md in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        text = md.read_text(encoding="utf-8")
        for name in set(re.findall(r"(?<![\w/.-])((?:[\w.-]+/)*[\w-]+\.md)\b", text)) - elsewhere:
            assert any(p.exists() for p in (md.parent / name, REPO / name, REPO / "docs" / name)), \
                f"{md.name} mentions missing {name}"


def test_readme_python_quick_start_runs(tmp_path, monkeypatch):
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert len(blocks) == 1, "one Python quick start"
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], "README.md quick start", "exec"), {"__name__": "__readme__"})
    assert (tmp_path / "turn.csv").exists()


def test_readme_names_what_the_demo_writes():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert "sahrs-demo/index.html" in readme and "report.html" not in readme
    from sahrs.evaluation import demo

    assert "index.html" in (demo.__doc__ or "")
    import argparse

    from sahrs.cli import demo as demo_cli

    sub = argparse.ArgumentParser().add_subparsers()
    demo_cli.register(sub)
    assert "under a minute" not in sub.choices["demo"].format_help()
    assert "under a minute" not in (demo.__doc__ or "")
