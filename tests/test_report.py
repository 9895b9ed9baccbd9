"""report.html and the PNG figures from real run folders: contents, folders that lack things, headless Chromium."""
import base64
import io
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pandas as pd
import pytest

from sumo_platoon.cli import main as cli

from conftest import SHORT

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("matplotlib")
pytestmark = pytest.mark.slow

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--hide-scrollbars"]
STATES = {"holds", "predicted", "fails", "not reached", "not met", "no data"}
FIGURES = ["headway", "speed", "time_space", "branch", "lemma_1", "flow_density"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """tests/data/short.toml as it is: 10 vehicles, 90 s; the platoon has not left the zone by then."""
    out = tmp_path_factory.mktemp("short")
    assert cli(["run", str(SHORT), "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def short_report(short_run):
    assert cli(["report", str(short_run)]) == 0
    return short_run / "report.html"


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
    from PIL import Image

    page = short_report.read_text(encoding="utf-8")
    for heading in ("Summary", "Detectors: measured against the target curve", "The theorem's hypotheses",
                    "Figures", "What the verdicts mean"):
        assert heading in page
    pngs = images(page)
    assert len(pngs) == len(FIGURES)
    for png in pngs:
        assert Image.open(io.BytesIO(png)).size[0] > 400
    table = pd.read_csv(short_run / "validation.csv")
    badges = re.findall(r'<span class="v v-[a-z]+">([a-z ]+)</span>', page)
    assert set(badges) <= STATES
    assert len(badges) == len(table) + 8    # the detectors and the theorem's eight rows
    for reason in table["reason"]:
        assert reason.replace("'", "&#x27;") in page


def test_verdicts_of_the_short_run(short_run):
    v = pd.read_csv(short_run / "validation.csv").set_index("detector")
    # 10 vehicles on the paper's ramp: -1.02 % from 1/T, within 0.1 % of the target curve
    assert v.at["e1_ramp_down", "flow_err"] < -0.01
    assert v.at["e1_ramp_down", "verdict"] == "holds" and abs(v.at["e1_ramp_down", "flow_target_err"]) < 0.001
    # the run ends at 90 s, before the last vehicles reach the zone
    for det in ("e1_zone", "e2_zone", "e1_ramp_up"):
        assert v.at[det, "verdict"] == "not reached", det
    assert "fails" not in set(v["verdict"])
    summary = json.loads((short_run / "summary.json").read_text())["validation"]
    assert summary["verdict"] == "holds" and summary["passed"]
    assert summary["not_reached"] == ["e1_zone", "e2_zone", "e1_ramp_up"]


def test_the_page_is_self_contained(short_report):
    page = short_report.read_text(encoding="utf-8")
    assert "<script" not in page.lower()
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert "url(" not in page and "@import" not in page


def test_a_folder_without_detectors_nor_trajectories_says_so(bare_run):
    assert cli(["report", str(bare_run)]) == 0
    page = (bare_run / "report.html").read_text(encoding="utf-8")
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
    assert cli(["report", str(stopped)]) == 0
    page = (stopped / "report.html").read_text(encoding="utf-8")
    assert "The run stopped early: status interrupted (interrupted by the user (Ctrl-C))" in page
    assert "No trajectories to draw" in page
    assert len(images(page)) == 1    # the flow-density diagram needs none


def test_a_validation_from_before_the_verdicts_asks_for_validate(short_run, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(short_run, old, ignore=shutil.ignore_patterns("report.html"))
    table = pd.read_csv(old / "validation.csv")
    table.drop(columns=["verdict", "reason", "docs"]).to_csv(old / "validation.csv", index=False)
    assert cli(["report", str(old)]) == 0
    assert f"run `sumo-platoon validate {old}`" in (old / "report.html").read_text(encoding="utf-8")
    assert cli(["validate", str(old)]) == 0 and "verdict" in pd.read_csv(old / "validation.csv")


@pytest.mark.parametrize("command", ["report", "plot"])
def test_a_folder_that_is_not_a_run_is_one_line_and_exit_2(command, tmp_path, capsys):
    assert cli([command, str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path) in err and "summary.json" in err and "Traceback" not in err
    assert cli([command, str(tmp_path / "nowhere")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_plot_writes_every_figure_as_png(short_run, tmp_path, capsys):
    assert cli(["plot", str(short_run), "--out", str(tmp_path), "--vehicles", "3,10"]) == 0
    written = capsys.readouterr().out.split()
    assert [Path(p).name for p in written] == [f"{name}.png" for name in FIGURES]
    for p in written:
        png = Path(p).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_flow_density_labels_do_not_overlap(short_run):
    from sumo_platoon.report import figures
    from sumo_platoon.report.folder import RunFolder

    run = RunFolder(short_run)
    fig = figures.flow_density_figure(run.validation, run.intervals, 1.0, run.v_range())
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text().startswith("e")]
    assert len(boxes) == int(run.validation["flow"].notna().sum())
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b)
    assert ax.get_ylim()[0] > 0     # the y axis does not start at 0


# --- automated vehicles in traffic ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def stream_run(tmp_path_factory):
    """scenarios/workzone_stream.toml for 150 s: every vehicle automated, platoons forming from the start."""
    out = tmp_path_factory.mktemp("stream")
    assert cli(["run", str(ROOT / "scenarios" / "workzone_stream.toml"), "--out", str(out), "--no-progress",
                "--end", "150"]) == 0
    assert cli(["report", str(out)]) == 0
    return out


def test_an_automation_folder_shows_its_platoon_sizes_and_its_figures(stream_run):
    from PIL import Image

    page = (stream_run / "report.html").read_text(encoding="utf-8")
    auto = json.loads((stream_run / "summary.json").read_text())["automation"]
    assert auto["platoons_formed"] >= 2
    row = re.search(r"platoons of two or more formed \(largest, cap\)</td><td class=num>([^<]+)<", page)
    assert row and row.group(1) == f"{auto['platoons_formed']} ({auto['largest_platoon']}, cap {auto['max_size']})"
    assert "joins / splits / cut-ins" in page and "hardest braking" in page
    assert "Detectors: the flow inside platoons" in page and "passages inside platoons" in page
    assert "the figures of one platoon (headway, speed, time-space, branch, Lemma 1) do not apply" in page
    (png,) = images(page)    # the platoon sizes; the figures of one platoon do not apply
    assert Image.open(io.BytesIO(png)).size[0] > 400
    assert 'alt="platoon sizes over time"' in page


def test_plot_of_an_automation_folder_draws_the_platoon_sizes(stream_run, tmp_path, capsys):
    from sumo_platoon.analysis.formation import on_road, vehicles_by_size
    from sumo_platoon.report import figures

    assert cli(["plot", str(stream_run), "--out", str(tmp_path)]) == 0
    assert [Path(p).name for p in capsys.readouterr().out.split()] == ["platoon_sizes.png"]
    sizes = pd.read_csv(stream_run / "platoon_sizes.csv")
    events = pd.read_csv(stream_run / "platoons.csv")
    # no more vehicles in platoons than automated vehicles on the road, at any second
    grid, _, vehicles = vehicles_by_size(sizes["time"], sizes["size"])
    assert (vehicles.sum(axis=1) <= on_road(events["time"], events["event"], grid)).all()
    ax = figures.platoon_sizes_figure(sizes, events, 10).axes[0]
    assert len(ax.collections) == sizes["size"].nunique()      # one band per size seen
    top = max(path.vertices[:, 1].max() for path in ax.collections[-1].get_paths())
    assert top == pytest.approx(vehicles.sum(axis=1).max())      # the stack's top: all vehicles in platoons
    (line,) = ax.lines
    assert line.get_ydata().max() >= top


# --- a compare folder ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compare_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    assert cli(["compare", str(SHORT), "--out", str(out), "--models", "paper", "krauss", "--end", "60",
                "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def compare_report(compare_run):
    assert cli(["report", str(compare_run)]) == 0
    return compare_run / "report.html"


def test_a_compare_folder_gets_one_page_with_every_model(compare_report):
    page = compare_report.read_text(encoding="utf-8")
    assert "Comparison report" in page and "Detector verdicts by model" in page
    for model in ("paper", "krauss"):
        assert f"<summary>{model}: completed</summary>" in page
    # every model at once (2), each model's time-space (2), the law's branches and Lemma 1 (paper only)
    assert len(images(page)) == 2 + 2 + 2
    assert len(page) < 1_500_000


def test_plot_of_a_compare_folder(compare_run, capsys):
    assert cli(["plot", str(compare_run)]) == 0
    names = {str(Path(p).relative_to(compare_run)) for p in capsys.readouterr().out.split()}
    assert {"last_vehicle.png", "flow_density_models.png", "paper/branch.png", "krauss/time_space.png"} <= names
    assert "krauss/branch.png" not in names      # SUMO's own model drives: no branch of the law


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
                              capture_output=True, text=True, timeout=120)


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
