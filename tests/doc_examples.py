#!/usr/bin/env python3
"""Run the worked examples of the documentation exactly as they are written.

    python tests/doc_examples.py README.md [--dir DIR]
    python tests/doc_examples.py docs/tutorial.md --dir runs/tutorial --outputs

An example is the part of a Markdown file between ``<!-- example -->`` and ``<!-- /example -->``.  Inside it,
in order:

- a fenced block with a ``title="NAME"`` (```` ```xml title="road.nod.xml" ````) is a file: it is written to
  NAME in the example's folder;
- a ``sh`` block is run with bash (``-e``: every command must succeed), a ``python`` block with Python,
  both in that folder, with the running interpreter's ``bin`` first on PATH (so ``sumo-platoon`` and
  ``python`` are the ones installed next to it);
- a ``text`` block is output, never run.

With ``--outputs``, when the line after a block is ``--8<-- "docs/generated/NAME.md"``, the block's output
is written there as a ``text`` block, for the page to include (``tools/docs_numbers.py --only tutorial``
does this).  ``tests/test_docs.py`` runs the README's example and the tutorial with this module.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- example -->", "<!-- /example -->"
FENCE = re.compile(r"^```(?P<lang>[\w-]*)(?P<info>[^\n]*)\n(?P<code>.*?)^```[ \t]*\n(?P<after>(?:[ \t]*\n)*"
                   r"(?:--8<-- \"(?P<include>[^\"]+)\"\n)?)", re.M | re.S)
TITLE = re.compile(r'title="([^"]+)"')


@dataclass(frozen=True)
class Block:
    """One fenced block of an example."""

    lang: str
    title: str | None      # a file's name
    code: str
    include: str | None    # the snippet included right after the block (where its output goes)

    @property
    def runs(self) -> bool:
        return self.title is None and self.lang in ("sh", "python")


def example_text(markdown: str) -> str:
    """The parts of a page between the example markers, joined."""
    parts = re.findall(re.escape(BEGIN) + r"(.*?)" + re.escape(END), markdown, re.S)
    if not parts:
        raise ValueError(f"no {BEGIN} ... {END} in the page")
    return "\n".join(parts)


def blocks(markdown: str) -> list[Block]:
    """The fenced blocks of a page's example, in order."""
    out = []
    for m in FENCE.finditer(example_text(markdown)):
        title = TITLE.search(m["info"])
        out.append(Block(m["lang"], title.group(1) if title else None, m["code"], m["include"]))
    return out


def environment() -> dict:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.pop("PYTHONPATH", None)
    env["COLUMNS"] = "120"
    return env


def run_block(block: Block, folder: Path, timeout: float) -> subprocess.CompletedProcess:
    cmd = ["bash", "-e", "-c", block.code] if block.lang == "sh" else [sys.executable, "-c", block.code]
    return subprocess.run(cmd, cwd=folder, env=environment(), capture_output=True, text=True, timeout=timeout)


def only_lines(block: Block, keep) -> Block | None:
    """The ``sh`` block with only the lines ``keep(line)`` accepts (None: none left); a ``python`` block whole
    if it accepts all of its lines, else None."""
    lines = [ln for ln in block.code.splitlines() if ln.strip()]
    if block.lang != "sh":
        return block if all(map(keep, lines)) else None
    kept = list(filter(keep, lines))
    return Block(block.lang, block.title, "\n".join(kept) + "\n", block.include) if kept else None


def run_example(page: Path, folder: Path, outputs: bool = False, timeout: float = 900.0, keep=None) -> list:
    """Write the files and run the blocks of ``page``'s example in ``folder``; raise on the first failure.

    ``keep(line)``: run only the commands (lines of ``sh`` blocks) it accepts, a part of an example whose parts
    are independent (a test runs the parts at once).  Returns ``(block, completed process)`` for every block run.
    """
    folder.mkdir(parents=True, exist_ok=True)
    done = []
    for block in blocks(Path(page).read_text(encoding="utf-8")):
        if block.title:
            (folder / block.title).parent.mkdir(parents=True, exist_ok=True)
            (folder / block.title).write_text(block.code, encoding="utf-8")
        elif block.runs and keep is not None and (block := only_lines(block, keep)) is None:
            continue
        elif block.runs:
            proc = run_block(block, folder, timeout)
            if proc.returncode != 0:
                raise RuntimeError(f"{page}: this block exited with {proc.returncode}:\n{block.code}\n"
                                   f"stdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}")
            done.append((block, proc))
            if outputs and block.include:
                shown = proc.stdout.replace(str(folder.resolve()) + "/", "").replace(str(folder) + "/", "")
                (ROOT / block.include).write_text(f"```text\n{shown.rstrip()}\n```\n", encoding="utf-8")
    return done


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path)
    ap.add_argument("--dir", type=Path, help="folder to run the example in (default: a new temporary one)")
    ap.add_argument("--outputs", action="store_true", help="write each block's output to the snippet after it")
    args = ap.parse_args(argv)
    if args.dir is None:
        import tempfile

        args.dir = Path(tempfile.mkdtemp(prefix="sumo-platoon-example-"))
    for block, proc in run_example(args.page, args.dir, args.outputs):
        print(f"$ {block.code.strip()}\n{proc.stdout.rstrip()}\n")
    print(f"ran the example of {args.page} in {args.dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
