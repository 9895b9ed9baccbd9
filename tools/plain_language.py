#!/usr/bin/env python3
"""How long the sentences of the documentation's prose are: the figures the plain-language test holds.

    python tools/plain_language.py                 # the figures over docs/ and README.md
    python tools/plain_language.py --longest 20    # and the 20 longest sentences, with their page and line
    python tools/plain_language.py --pages         # the figures page by page

Prose is what is left of a page once its code blocks, tables, headings, admonition markers, HTML, snippet
includes and link targets are taken out.  Generated pages (docs/generated/, the reference pages that
tools/docs_reference.py writes) are not prose written by hand, so they are not counted.  Nor is a
generated part of a page, between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` (tools/bench
writes one).  An inline code span counts as one word.  A sentence ends at a full stop, question mark or
exclamation mark followed by a space, at the end of a paragraph, and at the end of a list item.
"""
from __future__ import annotations

import argparse
import re
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Pages written by a script, not by hand (relative to the repository).
GENERATED = ("docs/generated/", "docs/reference/cli.md", "docs/reference/scenario.md", "docs/reference/run-folder.md")
#: Abbreviations whose full stop ends no sentence.
ABBREVIATIONS = ("e.g.", "i.e.", "etc.", "vs.", "cf.", "Fig.", "Eq.", "eq.", "No.", "approx.", "resp.", "al.")

_FENCE = re.compile(r"^\s*(```|~~~)")
_GENERATED_PART = re.compile(r"<!-- (\S+):begin -->.*?<!-- \1:end -->", re.S)
_LIST = re.compile(r"^\s*([-*+]|\d+[.)])\s+")
_CODE_SPAN = re.compile(r"(`+)(.+?)\1")
_IMAGE = re.compile(r"!\[[^\]]*\]\([^)]*\)")
_LINK = re.compile(r"\[([^\]]*)\]\([^)]*\)|\[([^\]]*)\]\[[^\]]*\]")
_HTML = re.compile(r"<!--.*?-->|</?[A-Za-z][^<>]*>", re.S)
_END = re.compile(r"(?<=[.?!])[\"')\]*_]*\s+")
_WORD = re.compile(r"[A-Za-z0-9]")


@dataclass(frozen=True)
class Sentence:
    """One sentence of prose: where it starts and its words."""

    page: str
    line: int
    text: str

    @property
    def words(self) -> int:
        return sum(1 for w in self.text.split() if _WORD.search(w))


def pages(root: Path = ROOT) -> list[Path]:
    """The pages written by hand: docs/**/*.md and README.md, without the generated ones."""
    found = sorted((root / "docs").rglob("*.md")) + [root / "README.md"]
    return [p for p in found if not str(p.relative_to(root)).startswith(GENERATED)]


def paragraphs(text: str) -> list[tuple[int, str]]:
    """The prose blocks of a Markdown page, each with its first line number (1-based)."""
    text = _GENERATED_PART.sub(lambda m: "\n" * m.group(0).count("\n"), text)   # keep the line numbers
    blocks, current, start = [], [], 0
    in_fence, in_comment, in_list, after_blank = None, False, False, True

    def flush():
        nonlocal current
        if current:
            blocks.append((start, " ".join(current)))
        current = []

    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        if in_fence:
            if line.strip().startswith(in_fence):
                in_fence = None
            continue
        if in_comment:
            in_comment = "-->" not in line
            continue
        fence = _FENCE.match(line)
        if fence:
            flush()
            in_fence = fence.group(1)
            continue
        if line.lstrip().startswith("<!--") and "-->" not in line:
            flush()
            in_comment = True
            continue
        if not line.strip():
            flush()
            after_blank = True
            continue
        indented = raw.startswith("    ") or raw.startswith("\t")
        if indented and after_blank and not in_list:
            continue   # an indented code block
        stripped = line.strip()
        if (stripped.startswith(("#", "|", "--8<--", ":::")) or re.match(r"^[!?]{3}\+?\s", stripped)
                or re.fullmatch(r"[-=*_ ]{3,}", stripped) or stripped.startswith("[") and "]:" in stripped):
            flush()   # a heading, a table row, a snippet, an admonition's marker, a rule, a link definition
            after_blank = indented and in_list
            continue
        item = _LIST.match(line)
        if item:
            flush()
            in_list = True
            line = line[item.end():]
        elif not indented and after_blank:
            in_list = False
        if not current:
            start = number
        current.append(line.strip())
        after_blank = False
    flush()
    return blocks


def prose(block: str) -> str:
    """A block's text as read: code spans one word, images gone, links their text, no HTML or emphasis marks."""
    text = _CODE_SPAN.sub("CODE", block)
    text = _IMAGE.sub(" ", text)
    text = _LINK.sub(lambda m: m.group(1) if m.group(1) is not None else m.group(2), text)
    text = _HTML.sub(" ", text)
    return re.sub(r"\*\*|(?<!\w)[*_]|[*_](?!\w)", "", text)


def split_sentences(text: str) -> list[str]:
    """The sentences of a block of prose."""
    guarded = text
    for i, abbr in enumerate(ABBREVIATIONS):
        guarded = guarded.replace(abbr, f"\0{i}\0")
    parts = [p for p in _END.split(guarded) if p.strip()]
    out = []
    for part in parts:
        for i, abbr in enumerate(ABBREVIATIONS):
            part = part.replace(f"\0{i}\0", abbr)
        out.append(part.strip())
    return out


def sentences(root: Path = ROOT) -> list[Sentence]:
    """Every sentence of prose over docs/ and README.md."""
    out = []
    for page in pages(root):
        name = str(page.relative_to(root))
        for line, block in paragraphs(page.read_text(encoding="utf-8")):
            for text in split_sentences(prose(block)):
                s = Sentence(name, line, text)
                if s.words:
                    out.append(s)
    return out


@dataclass(frozen=True)
class Figures:
    """The plain-language figures of a set of sentences."""

    sentences: int
    median_words: float
    over_40_pct: float
    longest: int

    def __str__(self):
        return (f"{self.sentences} sentences, median {self.median_words:g} words, {self.over_40_pct:.1f} % over 40 "
                f"words, longest {self.longest}")


def figures(found: list[Sentence]) -> Figures:
    """Count, median length, share over 40 words, longest."""
    words = [s.words for s in found]
    return Figures(len(words), statistics.median(words), 100 * sum(w > 40 for w in words) / len(words), max(words))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=ROOT, help="the repository (default: this one)")
    ap.add_argument("--longest", type=int, default=0, metavar="N", help="also print the N longest sentences")
    ap.add_argument("--pages", action="store_true", help="also print the figures of each page")
    args = ap.parse_args(argv)
    found = sentences(args.root)
    print(figures(found))
    if args.pages:
        for page in dict.fromkeys(s.page for s in found):
            print(f"  {page}: {figures([s for s in found if s.page == page])}")
    for s in sorted(found, key=lambda s: -s.words)[:args.longest]:
        print(f"{s.words:4d}  {s.page}:{s.line}  {s.text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
