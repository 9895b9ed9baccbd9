"""report.html from real run folders: contents, folders that lack things, and a headless-Chromium render."""
import base64
import io
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from sumo_platoon import report, run_files
from sumo_platoon.cli import main as cli

from conftest import SHORT

pytest.importorskip("matplotlib")

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--hide-scrollbars"]
STATES = {"holds", "predicted", "fails", "not reached", "not met", "no data"}


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """tests/data/short.toml as it is: 10 vehicles, 90 s; the zone's detectors are not reached by then."""
    out = tmp_path_factory.mktemp("short")
    assert cli(["run", str(SHORT), "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def short_report(short_run):
    return report.write_report(short_run)


@pytest.fixture(scope="module")
def bare_run(tmp_path_factory):
    """Detectors off and no trajectories logged."""
    out = tmp_path_factory.mktemp("bare")
    assert cli(["run", str(SHORT), "--out", str(out), "--no-progress", "--end", "20",
                "--set", "detectors.enabled=false", "--set", "output.vehicles=[]"]) == 0
    return out


def images(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)]


def test_the_page_holds_tables_and_every_figure(short_report, short_run):
    page = short_report.read_text(encoding="utf-8")
    assert short_report == short_run / "report.html"
    for heading in ("Summary", "Detectors: measured against the target curve", "The theorem's hypotheses",
                    "Figures", "What the verdicts mean"):
        assert heading in page
    pngs = images(page)
    assert len(pngs) == 5    # headway, speed, time-space, branch, flow-density
    from PIL import Image
    for png in pngs:
        assert Image.open(io.BytesIO(png)).size[0] > 400
    # one row per detector, each with a verdict of the four states
    table = run_files.read_validation(short_run)
    badges = re.findall(r'<span class="v v-[a-z]+">([a-z ]+)</span>', page)
    assert set(badges) <= STATES
    assert len(table) + 8 == len(badges)    # the detectors and the theorem's eight rows


def test_verdicts_of_the_short_run(short_run):
    v = report.verdict_table(short_run).set_index("detector")
    # 10 vehicles on the paper's ramp: -1.02 % from 1/T (the run's own check fails it), on Gamma* within 0.1 %
    assert not bool(v.at["e1_ramp_down", "passed"])
    assert v.at["e1_ramp_down", "state"] == "holds" and abs(v.at["e1_ramp_down", "gamma_err"]) < 0.001
    # the run ends at 90 s, before the platoon reaches the zone's detectors: not reached, not failed
    for det in ("e1_zone", "e2_zone", "e1_ramp_up"):
        assert v.at[det, "state"] == "not reached", det
    assert "fails" not in set(v["state"])


def test_the_page_is_self_contained(short_report):
    page = short_report.read_text(encoding="utf-8")
    assert "<script" not in page.lower()
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert "url(" not in page and "@import" not in page


def test_a_folder_without_detectors_nor_trajectories_says_so(bare_run):
    page = report.write_report(bare_run).read_text(encoding="utf-8")
    assert "Detectors were disabled in this run" in page
    assert "No trajectories were logged" in page
    assert images(page) == []
    assert "no trajectories logged: delta(t) unknown" in page


def test_a_run_that_stopped_early_says_so(short_run, tmp_path):
    stopped = tmp_path / "stopped"
    shutil.copytree(short_run, stopped, ignore=shutil.ignore_patterns("trajectories.*", "report.html"))
    summary = json.loads((stopped / "summary.json").read_text())
    summary |= {"status": "interrupted", "cause": "interrupted by the user (Ctrl-C)"}
    (stopped / "summary.json").write_text(json.dumps(summary))
    page = report.write_report(stopped).read_text(encoding="utf-8")
    assert "The run stopped early: status interrupted (interrupted by the user (Ctrl-C))" in page
    assert "No trajectories to draw" in page and "no trajectories.csv" in page
    assert len(images(page)) == 1    # the flow-density diagram needs none


def test_main_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert report.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path) in err and "summary.json" in err and "Traceback" not in err
    assert report.main([str(tmp_path / "nowhere")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_main_writes_the_page(bare_run, capsys):
    assert report.main([str(bare_run)]) == 0
    assert capsys.readouterr().out.strip() == str(bare_run / "report.html")


def test_flow_density_labels_do_not_overlap(short_run):
    from sumo_platoon import plots

    v = report.verdict_table(short_run)
    prof = run_files.read_profile(short_run)
    fig = plots.flow_density_figure(v, run_files.read_intervals(short_run), 1.0,
                                    (prof["v_desired"].min(), prof["v_desired"].max()))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text().startswith("e")]
    assert len(boxes) == int(v["flow"].notna().sum())
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b)
    assert ax.get_ylim()[0] > 0     # the y axis does not start at 0


def test_unknown_branch_labels_get_a_colour():
    import pandas as pd
    from sumo_platoon import plots

    traj = pd.DataFrame({"time": [0.1, 0.1, 0.2, 0.2], "index": [1, 2, 1, 2],
                         "mode": ["leader", "capped", "speed", "brand-new"]})
    fig = plots.branch_figure(traj)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(lab.startswith("brand-new") for lab in labels) and any("capped" in lab for lab in labels)


# --- a compare folder ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compare_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    assert cli(["compare", str(SHORT), "--out", str(out), "--models", "paper", "krauss", "--end", "60"]) == 0
    return out


@pytest.fixture(scope="module")
def compare_report(compare_run):
    return report.write_report(compare_run)


def test_a_compare_folder_gets_one_page_with_every_model(compare_report):
    page = compare_report.read_text(encoding="utf-8")
    assert "Comparison report" in page
    for model in ("paper", "krauss"):
        assert f"<summary>{model}: completed</summary>" in page
    assert "Detector verdicts by model" in page
    assert len(images(page)) >= 2 + 2 * 4    # two figures of all models, four or five per model


# --- in a browser -------------------------------------------------------------------------------------
PROBE = """<pre id="probe"></pre><script>
window.__errors = [];
window.addEventListener('error', e => window.__errors.push(String(e.message || (e.target && e.target.src) || e)), true);
window.addEventListener('load', () => {
  const imgs = Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight, i.alt]);
  document.getElementById('probe').textContent = JSON.stringify({imgs, errors: window.__errors,
    width: document.documentElement.scrollWidth, height: document.documentElement.scrollHeight});
});
</script>"""


def chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium)")
    return exe


def run_chromium(exe, *args):
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=60)


def render_probe(exe, page: Path, tmp_path: Path) -> dict:
    """The page plus a probe script (in a copy: the report itself has none), its DOM dumped after load."""
    probed = tmp_path / "probed.html"
    probed.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    proc = run_chromium(exe, "--virtual-time-budget=5000", "--window-size=1280,4000", "--dump-dom", probed.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    found = re.search(r'<pre id="probe">(.*?)</pre>', proc.stdout, flags=re.S)
    assert found and found.group(1), proc.stdout[-2000:]
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def check_screenshot(exe, page: Path, shot: Path):
    proc = run_chromium(exe, f"--screenshot={shot}", "--window-size=1280,4000", page.as_uri())
    assert proc.returncode == 0 and shot.is_file(), proc.stderr[-2000:]
    from PIL import Image, ImageStat
    im = Image.open(shot).convert("L")
    assert im.size == (1280, 4000)
    assert ImageStat.Stat(im).stddev[0] > 10      # not a blank page


@pytest.mark.parametrize("folder", ["short_report", "compare_report"])
def test_chromium_renders_every_figure(folder, request, tmp_path):
    exe = chromium()
    page = request.getfixturevalue(folder)
    probe = render_probe(exe, page, tmp_path)
    assert probe["errors"] == []
    assert probe["imgs"] and all(complete and w > 0 and h > 0 for complete, w, h, _ in probe["imgs"])
    assert len(probe["imgs"]) == len(images(page.read_text(encoding="utf-8")))
    assert probe["width"] <= 1280    # wide tables scroll inside their box, not the page
    check_screenshot(exe, page, tmp_path / "page.png")
