"""summary.json as one typed object: what the writer writes the reader gives back, and a file that is not one of
this version's is one line (no SUMO needed)."""
import json
import subprocess
import sys

import pytest

from sumo_platoon import __version__
from sumo_platoon.io.summary import Summary, SummaryError, conditional, declared, read_summary, write_summary


def test_written_and_read_back(tmp_path):
    s = Summary(status="completed", cause="", steps=12, theorem={"warnings": []}, package_version=__version__)
    s["my_hook_figure"] = 3.5                       # a run hook's entry
    write_summary(tmp_path / "summary.json", s)
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data == {"status": "completed", "cause": "", "steps": 12, "package_version": __version__,
                    "theorem": {"warnings": []}, "my_hook_figure": 3.5}
    back = read_summary(tmp_path / "summary.json")
    assert back == s and back.steps == 12 and back["my_hook_figure"] == 3.5 and back.extra == {"my_hook_figure": 3.5}
    assert "reason" not in back and back.get("reason") is None     # an unset entry is not written
    with pytest.raises(KeyError):
        back["reason"]


def test_every_entry_is_declared_with_a_meaning():
    entries = declared()
    assert {"status", "cause", "validation", "automation", "trajectory_sha256"} <= set(entries)
    assert all(doc for doc in entries.values())
    assert set(conditional()) < set(entries) and "status" not in conditional()


@pytest.mark.parametrize("text, words", [
    ('{"status": "completed", "package_version": "0.1.0"}', "is from an older version (sumo_platoon 0.1.0)"),
    ("[1, 2]", "not a JSON object"),
    ("{ not json", "not readable as JSON"),
])
def test_a_file_that_is_not_a_summary_of_this_version_is_one_line(tmp_path, text, words):
    path = tmp_path / "summary.json"
    path.write_text(text)
    with pytest.raises(SummaryError) as info:
        read_summary(path)
    message = str(info.value)
    assert message.startswith(str(path)) and words in message and "\n" not in message


def test_an_older_folder_is_one_line_from_a_command(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "summary.json").write_text('{"status": "completed", "package_version": "0.1.0"}')
    done = subprocess.run([sys.executable, "-m", "sumo_platoon", "validate", str(tmp_path / "old")],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"error: {tmp_path / 'old' / 'summary.json'}: is from an older version (sumo_platoon 0.1.0): run the "
        "scenario again with this one"]
