"""The small things a SUMO user expects of a command: --version, plain help texts, a quiet closed pipe."""
from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from sumo_platoon import __version__
from sumo_platoon.cli import build_parser, main

from conftest import SHORT

#: reStructuredText and Sphinx markup that must not reach a terminal.
MARKUP = re.compile(r"``|:(func|class|mod|meth|data|attr):`|\.\. \w+::")


def help_texts():
    """The top-level help and every subcommand's, as argparse formats them."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, type(parser._subparsers._group_actions[0])))
    return {"sumo-platoon": parser.format_help(), **{f"sumo-platoon {name}": p.format_help()
                                                      for name, p in sub.choices.items()}}


def test_version_names_this_package_and_sumo(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    out = capsys.readouterr().out
    assert done.value.code == 0
    assert out.startswith(f"sumo-platoon {__version__} (SUMO 1.28.0, Python ")


@pytest.mark.parametrize("command", sorted(help_texts()))
def test_help_has_no_markup(command):
    text = help_texts()[command]
    assert not MARKUP.search(text), f"{command} --help shows markup: {MARKUP.search(text).group(0)!r}"


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["init", "{tmp}"],
                                  ["check", str(SHORT)]], ids=lambda a: " ".join(a[:1]))
def test_a_closed_pipe_ends_quietly(tmp_path, args):
    # `sumo-platoon ... | head` when head has gone before the output is flushed: no traceback, no
    # "Exception ignored" from Python's own flush at exit
    read, write = os.pipe()
    os.close(read)
    argv = [a.format(tmp=tmp_path / "road") for a in args]
    proc = subprocess.run([sys.executable, "-m", "sumo_platoon", *argv], stdout=write, stderr=subprocess.PIPE,
                          text=True)
    os.close(write)
    assert proc.stderr == ""
    assert proc.returncode in (0, 1)


def test_help_through_head_in_a_shell():
    proc = subprocess.run(f"'{sys.executable}' -m sumo_platoon --help | head -n 2", shell=True,
                          capture_output=True, text=True)
    assert proc.stdout.startswith("usage: sumo-platoon")
    assert proc.stderr == ""
