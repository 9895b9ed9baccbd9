#!/usr/bin/env python3
"""The code's size figures at two git revisions: the longest function, the largest class, the widest signature.

    python tools/code_size.py                                  # 61d3183 (before issue 21's stepper) and HEAD
    python tools/code_size.py REV_A REV_B                      # any two revisions
    python tools/code_size.py --markdown docs/generated/code-size.md   # and write the table there

Every ``.py`` file under ``sumo_platoon/`` at a revision is read with ``git show`` (nothing is checked out) and
parsed with ``ast``.  How each figure is counted:

- a function's length: its lines from ``def`` to its last line (decorators left out), as
  ``tests/test_architecture.py`` counts them;
- a class's size: its lines from ``class`` to its last line, and its methods (the functions of its own body);
- a signature's width: its parameters (``*args`` and ``**kwargs`` count one each), without the ``self`` or ``cls``
  of a method;
- modules and lines: the ``.py`` files under ``sumo_platoon/sumo/`` and their lines (blank and comment lines too).

A tie goes to the first in file order.  ``tools/docs_numbers.py --only architecture`` writes the table the
architecture page includes.
"""
from __future__ import annotations

import argparse
import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "sumo_platoon"
ROOM = "sumo_platoon/sumo/"
#: The last commit before issue 21's stepper: ``sumo/controller.py``, ``sumo/batch.py`` and ``sumo/run.py``.
BEFORE = "61d3183"


class RevisionError(Exception):
    """A revision git does not know, or a file that does not parse."""


@dataclass(frozen=True)
class Found:
    """One function or class: its qualified name, its file and a figure (lines or parameters)."""

    name: str
    path: str
    value: int
    methods: int = 0


@dataclass(frozen=True)
class Sizes:
    """The figures of one revision."""

    revision: str          # as given
    commit: str            # its short hash
    longest_function: Found
    largest_class: Found
    widest_signature: Found
    room_modules: int      # .py files under sumo_platoon/sumo/
    room_lines: int
    package_modules: int   # .py files under sumo_platoon/
    package_lines: int


def git(*args: str) -> str:
    proc = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RevisionError(f"git {' '.join(args)}: {proc.stderr.strip() or 'failed'}")
    return proc.stdout


def sources(revision: str) -> dict[str, str]:
    """Every ``.py`` file under ``sumo_platoon/`` at ``revision``: path -> text (one ``git cat-file`` for all)."""
    paths = [p for p in git("ls-tree", "-r", "--name-only", revision, "--", PACKAGE).splitlines() if p.endswith(".py")]
    if not paths:
        raise RevisionError(f"revision {revision} has no .py file under {PACKAGE}/")
    batch = "".join(f"{revision}:{p}\n" for p in paths).encode()
    out = subprocess.run(["git", "cat-file", "--batch"], cwd=ROOT, input=batch, capture_output=True, check=True).stdout
    texts, at = {}, 0
    for path in paths:
        header_end = out.index(b"\n", at)
        size = int(out[at:header_end].split()[2])
        texts[path] = out[header_end + 1:header_end + 1 + size].decode("utf-8")
        at = header_end + 1 + size + 1   # the object, then a newline
    return texts


def _parameters(node: ast.FunctionDef | ast.AsyncFunctionDef, in_class: bool) -> int:
    a = node.args
    names = [p.arg for p in a.posonlyargs + a.args]
    if in_class and names and names[0] in ("self", "cls") and not _is_static(node):
        names = names[1:]
    return len(names) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)


def _is_static(node) -> bool:
    return any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in node.decorator_list)


def _lines(node) -> int:
    return node.end_lineno - node.lineno + 1


def definitions(path: str, text: str):
    """(kind, qualified name, node, in a class body) of every function and class of a file, in file order."""
    try:
        tree = ast.parse(text, filename=path)
    except SyntaxError as exc:
        raise RevisionError(f"{path}: does not parse ({exc.msg}, line {exc.lineno})") from None
    module = path[:-3].replace("/", ".").removesuffix(".__init__")

    def walk(body, prefix, in_class):
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield "function", f"{prefix}.{node.name}", node, in_class
                yield from walk(node.body, f"{prefix}.{node.name}", False)
            elif isinstance(node, ast.ClassDef):
                yield "class", f"{prefix}.{node.name}", node, False
                yield from walk(node.body, f"{prefix}.{node.name}", True)
            elif hasattr(node, "body"):   # if/try/with blocks at module or class level
                for field in ("body", "orelse", "finalbody", "handlers"):
                    yield from walk(getattr(node, field, []), prefix, in_class)

    yield from walk(tree.body, module, False)


def _largest(items: list[Found]) -> Found:
    best = items[0]
    for f in items[1:]:
        if f.value > best.value:
            best = f
    return best


def measure(revision: str) -> Sizes:
    """The figures of ``revision``."""
    commit = git("rev-parse", "--short", f"{revision}^{{commit}}").strip()
    texts = sources(revision)
    functions, classes, signatures = [], [], []
    for path in sorted(texts):
        for kind, name, node, in_class in definitions(path, texts[path]):
            if kind == "function":
                functions.append(Found(name, path, _lines(node)))
                signatures.append(Found(name, path, _parameters(node, in_class)))
            else:
                methods = sum(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) for n in node.body)
                classes.append(Found(name, path, _lines(node), methods))
    room = [t for p, t in texts.items() if p.startswith(ROOM)]
    return Sizes(revision, commit, _largest(functions), _largest(classes), _largest(signatures), len(room),
                 sum(len(t.splitlines()) for t in room), len(texts), sum(len(t.splitlines()) for t in texts.values()))


def _where(f: Found) -> str:
    short = f.name.removeprefix(PACKAGE + ".")
    return f"`{short}` ({f.path.removeprefix(PACKAGE + '/')})"


def table(sizes: list[Sizes]) -> str:
    """A Markdown table: one column per revision."""
    rows = [("longest function", lambda s: f"{_where(s.longest_function)}: {s.longest_function.value} lines"),
            ("largest class", lambda s: f"{_where(s.largest_class)}: {s.largest_class.value} lines, "
                                        f"{s.largest_class.methods} methods"),
            ("widest signature", lambda s: f"{_where(s.widest_signature)}: {s.widest_signature.value} parameters"),
            ("modules in `sumo_platoon/sumo/`", lambda s: str(s.room_modules)),
            ("lines in `sumo_platoon/sumo/`", lambda s: f"{s.room_lines:,}"),
            ("modules in `sumo_platoon/`", lambda s: str(s.package_modules)),
            ("lines in `sumo_platoon/`", lambda s: f"{s.package_lines:,}")]
    head = "| | " + " | ".join(f"`{s.revision}`" + (f" ({s.commit})" if s.commit != s.revision else "")
                                for s in sizes) + " |"
    lines = [head, "|---" * (len(sizes) + 1) + "|"]
    lines += ["| " + name + " | " + " | ".join(cell(s) for s in sizes) + " |" for name, cell in rows]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("revisions", nargs="*", default=[BEFORE, "HEAD"], metavar="REV",
                    help=f"git revisions to measure (default: {BEFORE} HEAD)")
    ap.add_argument("--markdown", type=Path, help="also write the table to this file")
    args = ap.parse_args(argv)
    try:
        sizes = [measure(rev) for rev in args.revisions]
    except RevisionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = table(sizes)
    print(text, end="")
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
