"""The documentation reads plainly: short sentences over docs/ and README.md (prose only)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("plain_language", ROOT / "tools" / "plain_language.py")
plain = importlib.util.module_from_spec(_spec)
sys.modules["plain_language"] = plain   # dataclasses look their module up there
_spec.loader.exec_module(plain)

MEDIAN_WORDS, OVER_40_PCT, LONGEST = 18, 3.0, 60

PAGE = """# A heading that is not prose at all

One sentence here, e.g. with an abbreviation. A second one follows [with a link](other.md#anchor)!
Is `sumo-platoon run SCENARIO --out DIR` one word? Yes.

```sh
sumo-platoon run a b c d e f g h i j k l m n o p
```

| a | table | row |
|---|---|---|

!!! note "An admonition's title"
    Its body is prose.

- a list item without a full stop
- another item. With two sentences

--8<-- "docs/generated/some-table.md"

<!-- bench:begin -->
A sentence that a tool wrote.
<!-- bench:end -->

![an image's alt text](img/x.png) After the image.

    indented code after a paragraph, not prose
<!-- a comment
over two lines -->
"""


def test_the_counter_keeps_prose_and_drops_the_rest(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "page.md").write_text(PAGE, encoding="utf-8")
    (tmp_path / "docs" / "generated").mkdir()
    (tmp_path / "docs" / "generated" / "table.md").write_text("A generated sentence.\n", encoding="utf-8")
    (tmp_path / "README.md").write_text("The README's only sentence.\n", encoding="utf-8")
    found = [s.text for s in plain.sentences(tmp_path)]
    assert found == [
        "One sentence here, e.g. with an abbreviation.",
        "A second one follows with a link!",
        "Is CODE one word?", "Yes.",
        "Its body is prose.",
        "a list item without a full stop",
        "another item.", "With two sentences",
        "After the image.",
        "The README's only sentence.",
    ]
    figures = plain.figures(plain.sentences(tmp_path))
    assert (figures.sentences, figures.longest) == (10, 7)


def test_the_docs_read_plainly():
    found = plain.sentences()
    assert {s.page for s in found} >= {"README.md", "docs/architecture.md", "docs/index.md"}
    figures = plain.figures(found)
    longest = sorted(found, key=lambda s: -s.words)[:8]
    shown = "\n".join(f"  {s.words} words, {s.page}:{s.line}: {s.text}" for s in longest)
    assert figures.median_words <= MEDIAN_WORDS and figures.over_40_pct <= OVER_40_PCT \
        and figures.longest <= LONGEST, f"{figures} (goal: median <= {MEDIAN_WORDS}, <= {OVER_40_PCT:g} % over " \
                                        f"40 words, none over {LONGEST}); the longest:\n{shown}"
