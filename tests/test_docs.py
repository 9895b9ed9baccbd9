"""The documentation against the code: generated reference pages, run folders, worked examples, the site."""
from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import doc_examples
from conftest import SHORT

ROOT = Path(__file__).resolve().parents[1]


def tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module   # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


docs_reference = tool("docs_reference")


@pytest.mark.parametrize("page", sorted(docs_reference.PAGES))
def test_reference_page_is_what_the_code_declares(page):
    written = (ROOT / "docs" / "reference" / page).read_text(encoding="utf-8")
    assert written == docs_reference.PAGES[page](), \
        f"docs/reference/{page} differs from the code: run python tools/docs_reference.py and commit it"


def test_every_scenario_key_has_a_meaning_and_its_check_a_rule():
    from sumo_platoon.scenario.schema import TABLES, keys_of

    tables = list(TABLES.values())
    tables += [s.table for t in TABLES.values() for s in keys_of(t).values() if s.table is not None]
    for table in tables:
        for name, spec in keys_of(table).items():
            assert spec.key.doc.strip(), f"{table.__name__}.{name} has no doc"
            if spec.key.check is not None:
                assert docs_reference.rule_text(spec.key.check), f"{table.__name__}.{name}: check without a rule"


def test_scenario_reference_lists_every_key_under_its_table():
    from sumo_platoon.scenario.schema import TABLES, keys_of

    page = (ROOT / "docs" / "reference" / "scenario.md").read_text(encoding="utf-8")
    sections = dict(re.findall(r"^## `\[\[?(\w+)\]\]?`\n(.*?)(?=^## |\Z)", page, re.M | re.S))   # [[scripted]] too
    assert list(sections) == list(TABLES)
    for name, table in TABLES.items():
        for key in keys_of(table):
            assert f"| `{key}` |" in sections[name], f"[{name}] {key} missing from its section"


def test_cli_reference_has_every_command_and_option():
    from sumo_platoon.cli import build_parser

    page = (ROOT / "docs" / "reference" / "cli.md").read_text(encoding="utf-8")
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        assert f"## sumo-platoon {name}\n" in page
        for action in p._actions:
            for opt in action.option_strings:
                if opt not in ("-h", "--help"):
                    assert f"`{opt}" in page, f"sumo-platoon {name} {opt} missing"


# --- the run folder reference against a real run ----------------------------------------------------------
@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("short") / "run"
    proc = subprocess.run([sys.executable, "-m", "sumo_platoon", "run", str(SHORT), "--out", str(out),
                           "--no-progress", "--csv"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.slow
def test_run_folder_has_the_declared_files(short_run):
    from sumo_platoon.sumo.readouts.contents import ALWAYS, RUN_FILES

    declared = {name.strip() for f in RUN_FILES for name in f.name.split(",")}
    present = {p.name for p in short_run.iterdir()}
    assert present <= declared, f"files not in sumo_platoon/sumo/readouts/contents.py: {sorted(present - declared)}"
    always = {f.name for f in RUN_FILES if f.when == ALWAYS}
    assert always <= present, f"declared as always written, missing: {sorted(always - present)}"


@pytest.mark.slow
def test_run_folder_csv_columns_are_the_declared_ones(short_run):
    from sumo_platoon.sumo.readouts.contents import COLUMNS, CONDITIONAL_COLUMNS, RUN_FILES

    checked = 0
    for f in RUN_FILES:
        path = short_run / f.name
        if not f.columns or not path.is_file() or path.suffix != ".csv":
            continue
        actual = list(pd.read_csv(path, nrows=0).columns)
        expected = [c for c in COLUMNS[f.columns] if (f.columns, c) not in CONDITIONAL_COLUMNS]
        assert actual == expected, f"{f.name}: written {actual}, declared {expected}"
        checked += 1
    assert checked >= 6


@pytest.mark.slow
def test_summary_entries_are_the_declared_ones(short_run):
    from sumo_platoon.sumo.readouts.contents import CONDITIONAL_SUMMARY, SUMMARY

    summary = json.loads((short_run / "summary.json").read_text())
    assert set(summary) <= set(SUMMARY), f"undeclared summary entries: {sorted(set(summary) - set(SUMMARY))}"
    unconditional = {k for k in SUMMARY if k not in CONDITIONAL_SUMMARY} | {"validation"}
    assert unconditional <= set(summary), f"declared but not written: {sorted(unconditional - set(summary))}"
    for name, entries in SUMMARY.items():
        if isinstance(entries, dict) and name in summary:
            assert set(summary[name]) <= set(entries), f"summary.json {name}: {set(summary[name]) - set(entries)}"
            always = {k for k, doc in entries.items() if not doc.startswith("with [")}   # "with [automation]: ..."
            assert always <= set(summary[name]), f"summary.json {name} lacks {always - set(summary[name])}"


# --- the worked examples --------------------------------------------------------------------------------
def test_readme_is_the_front_door():
    readme = (ROOT / "README.md").read_bytes()
    assert len(readme) < 15_000, f"README.md is {len(readme)} bytes"
    text = readme.decode()
    for target in re.findall(r"\]\(((?:docs/)[^)#]+)", text):
        assert (ROOT / target).exists(), f"README links to {target}, which is not there"


def test_readme_quick_start_runs_the_tests_as_ci_does():
    ci = (ROOT / ".ci" / "run").read_text()
    readme = (ROOT / "README.md").read_text()
    test_command = next(line for line in ci.splitlines() if "pytest" in line)
    assert test_command in readme


@pytest.mark.slow
def test_readme_worked_example_runs_as_written(tmp_path):
    done = doc_examples.run_example(ROOT / "README.md", tmp_path)
    assert [b.lang for b, _ in done] and (tmp_path / "run" / "summary.json").is_file()
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "completed"


#: The tutorial's three independent parts, each a folder: the command lines of each, and what each leaves.
TUTORIAL_PARTS = {
    "run": (lambda ln: " disturbed" not in ln and " cmp" not in ln, ["run/report.html", "run/summary.json"]),
    "disturbed": (lambda ln: " disturbed" in ln, ["disturbed/summary.json"]),
    "cmp": (lambda ln: " cmp" in ln, ["cmp/comparison.csv", "cmp/report.html"]),
}


def test_the_tutorial_s_parts_take_every_command_once():
    lines = [ln for b in doc_examples.blocks((ROOT / "docs" / "tutorial.md").read_text(encoding="utf-8"))
             if b.runs for ln in b.code.splitlines() if ln.strip()]
    assert len(lines) >= 8
    assert all(sum(keep(ln) for keep, _ in TUTORIAL_PARTS.values()) == 1 for ln in lines), lines


@pytest.mark.slow
@pytest.mark.parametrize("part", sorted(TUTORIAL_PARTS))
def test_tutorial_runs_as_written(tmp_path, part):
    # each part in a folder of its own (the parts run at once under pytest-xdist), in the page's order
    keep, leaves = TUTORIAL_PARTS[part]
    done = doc_examples.run_example(ROOT / "docs" / "tutorial.md", tmp_path, keep=keep)
    assert done and all((tmp_path / name).is_file() for name in leaves)


def test_example_blocks_are_found_in_order():
    page = ("text\n<!-- example -->\n```xml title=\"a.xml\"\n<a/>\n```\n\n```sh\necho hi\n```\n\n"
            "--8<-- \"docs/generated/x.md\"\n\n```text\nhi\n```\n<!-- /example -->\n```sh\nnot me\n```\n")
    got = doc_examples.blocks(page)
    assert [(b.lang, b.title, b.include, b.runs) for b in got] == [
        ("xml", "a.xml", None, False), ("sh", None, "docs/generated/x.md", True), ("text", None, None, False)]


@pytest.mark.slow
def test_readme_main_job_without_the_install(tmp_path):
    # the first quick-start command after its venv and pip steps, with this interpreter's scripts
    readme = (ROOT / "README.md").read_text()
    line = next(ln for ln in readme.splitlines() if "sumo-platoon run scenarios/workzone.toml" in ln)
    steps = [s.strip() for s in line.split("&&") if " -m venv " not in s and "pip install" not in s]
    repo = tmp_path / "repo"
    shutil.copytree(ROOT / "scenarios", repo / "scenarios")
    shutil.copytree(ROOT / "sumo_platoon", repo / "sumo_platoon")
    bin_dir = str(Path(sys.executable).parent)
    for step in steps:
        step = step.replace(".venv/bin/", bin_dir + "/")
        proc = subprocess.run(step, shell=True, cwd=repo, capture_output=True, text=True)
        assert proc.returncode == 0, f"{step}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    assert len(steps) == 2, steps
    assert (repo / "runs" / "workzone" / "summary.json").is_file()
    assert (repo / "runs" / "workzone" / "report.html").stat().st_size > 10_000


# --- the site ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_mkdocs_build_strict(tmp_path):
    if shutil.which("mkdocs", path=str(Path(sys.executable).parent)) is None:
        pytest.skip("mkdocs is not installed: pip install -e '.[docs]' (.ci/run installs it before the tests)")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "site" / "reference" / "scenario" / "index.html").is_file()
