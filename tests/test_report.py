"""`report`, `compare` and `demo` end to end."""

from __future__ import annotations

import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from pafart_tools.replay import replay


@pytest.fixture(scope="module")
def two_bundles(tmp_path_factory: pytest.TempPathFactory, smoke_log: Path) -> list[Path]:
    out = tmp_path_factory.mktemp("bundles")
    return [replay(smoke_log, out / model, model=model).path for model in ("pafartna", "fartna")]


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.images: list[dict] = []
        self.cells: list[str] = []
        self.in_table = False
        self.errors: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in ("img", "meta", "br"):
            self.stack.append(tag)
        if tag == "img":
            self.images.append(dict(attrs))
        if tag == "table":
            self.in_table = True

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unbalanced </{tag}>")
        else:
            self.stack.pop()
        if tag == "table":
            self.in_table = False

    def handle_data(self, data):
        if self.in_table and data.strip():
            self.cells.append(data.strip())


def test_report_of_two_bundles(two_bundles: list[Path], tmp_path: Path) -> None:
    import matplotlib.image

    out = tmp_path / "report.html"
    result = CliRunner().invoke(cli, ["report", *map(str, two_bundles), "-o", str(out),
                                      "--save-table", str(tmp_path / "table.csv")])
    assert result.exit_code == 0, result.output
    page = _Page()
    page.feed(out.read_text())
    assert page.errors == [] and page.stack == []
    trials = [json.loads((b / "info.json").read_text()) for b in two_bundles]
    n_trials = 2  # the smoke scenario
    scene_images = [i for i in page.images if i.get("class") == "scene"]
    assert len(scene_images) == n_trials * len(two_bundles)
    assert all(i["src"].startswith("data:image/png;base64,") for i in page.images)
    for bundle in two_bundles:
        summary = json.loads((bundle / "summary.json").read_text())
        for key in ("false_occupied_area", "phantom_fars", "n_categories"):
            value = summary[key]
            assert f"{value:.6g}" in page.cells, key
    assert {t["model"] for t in trials} == {"pafartna", "fartna"}
    pngs = sorted((tmp_path / "report_figures").glob("*.png"))
    assert len(pngs) == len(page.images)
    for png in pngs:
        pixels = matplotlib.image.imread(png)
        assert pixels.std() > 0.01, png  # not blank
    table = (tmp_path / "table.csv").read_text().splitlines()
    assert table[0].startswith("bundle,") and len(table) == 3


def test_trials_table_has_a_row_per_bundle_and_trial(two_bundles: list[Path],
                                                     tmp_path: Path) -> None:
    import csv

    out = tmp_path / "report.html"
    result = CliRunner().invoke(cli, ["report", *map(str, two_bundles), "-o", str(out),
                                      "--save-trials", str(tmp_path / "trials.csv")])
    assert result.exit_code == 0, result.output
    with open(tmp_path / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    expected = []
    for bundle in two_bundles:
        with open(bundle / "trials.csv") as f:
            expected += list(csv.DictReader(f))
    assert [(r["trial"], r["path_length"]) for r in rows] == \
        [(r["trial"], r["path_length"]) for r in expected]
    assert 'id="T_trials"' in out.read_text()
    bad = CliRunner().invoke(cli, ["report", *map(str, two_bundles), "-o",
                                   str(tmp_path / "other.html"), "--save-trials",
                                   str(tmp_path / "t.txt")])
    assert bad.exit_code == 2 and "t.txt: a table is written as .csv, .md" in bad.stderr
    assert not (tmp_path / "other.html").exists()


def test_compare_identical_passes(two_bundles: list[Path]) -> None:
    result = CliRunner().invoke(cli, ["compare", str(two_bundles[0]), str(two_bundles[0])])
    assert result.exit_code == 0, result.output
    assert "No regression" in result.stdout


def test_compare_worse_false_area_fails_naming_it(two_bundles: list[Path], tmp_path: Path):
    worse = tmp_path / "worse"
    shutil.copytree(two_bundles[0], worse)
    summary = json.loads((worse / "summary.json").read_text())
    summary["false_occupied_area"] += 1.0
    (worse / "summary.json").write_text(json.dumps(summary))
    result = CliRunner().invoke(cli, ["compare", str(two_bundles[0]), str(worse)])
    assert result.exit_code == 1
    assert "REGRESSION" in result.stderr and "false_occupied_area" in result.stderr
    assert "phantom_fars" not in result.stderr


def test_compare_within_tolerance_passes(two_bundles: list[Path], tmp_path: Path) -> None:
    near = tmp_path / "near"
    shutil.copytree(two_bundles[0], near)
    summary = json.loads((near / "summary.json").read_text())
    summary["false_occupied_area"] += 0.01  # abs_tol is 0.02 m²
    (near / "summary.json").write_text(json.dumps(summary))
    assert CliRunner().invoke(cli, ["compare", str(two_bundles[0]), str(near)]).exit_code == 0


def test_compare_directories_match_by_model_and_log(two_bundles: list[Path], tmp_path: Path):
    base, new = tmp_path / "base", tmp_path / "new"
    for d in (base, new):
        d.mkdir()
        for b in two_bundles:
            shutil.copytree(b, d / b.name)
    result = CliRunner().invoke(cli, ["compare", str(base), str(new)])
    assert result.exit_code == 0
    assert "pafartna:smoke" in result.stdout and "fartna:smoke" in result.stdout
    shutil.rmtree(new / two_bundles[1].name)
    result = CliRunner().invoke(cli, ["compare", str(base), str(new)])
    assert result.exit_code == 2 and "no bundle for fartna:smoke" in result.stderr


@pytest.mark.parametrize("damage", ["missing-metric", "malformed-json", "not-a-bundle"])
def test_compare_bad_input_exit_2(two_bundles: list[Path], tmp_path: Path, damage: str):
    bad = tmp_path / "bad"
    shutil.copytree(two_bundles[0], bad)
    if damage == "missing-metric":
        summary = json.loads((bad / "summary.json").read_text())
        del summary["rejection"]
        (bad / "summary.json").write_text(json.dumps(summary))
        needle = "no metric 'rejection'"
    elif damage == "malformed-json":
        (bad / "summary.json").write_text("{not json")
        needle = "malformed bundle JSON"
    else:
        shutil.rmtree(bad)
        bad.mkdir()
        needle = "holds no bundles"
    result = CliRunner().invoke(cli, ["compare", str(two_bundles[0]), str(bad)])
    assert result.exit_code == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0]


def test_demo_runs_end_to_end(tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["demo", "-o", str(tmp_path / "demo")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "demo" / "report.html").is_file()
    assert "Report:" in result.stdout
    assert len(list((tmp_path / "demo").glob("exp2-object-removed-*"))) == 3


def test_report_renders_in_headless_chromium(two_bundles: list[Path], tmp_path: Path) -> None:
    import matplotlib.image

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (.ci/run installs Debian's chromium)")
    out = tmp_path / "report.html"
    CliRunner().invoke(cli, ["report", *map(str, two_bundles), "-o", str(out)])
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
                    "--window-size=1200,1600", out.as_uri()],
                   capture_output=True, timeout=120, check=False)
    assert shot.is_file()
    pixels = matplotlib.image.imread(shot)
    assert pixels.std() > 0.02 and np.mean(pixels[..., :3] < 0.5) > 0.001  # text and figures


@pytest.mark.parametrize(("fmt", "magic", "embedded"), [("svg", b"<?xml", "image/svg+xml"),
                                                        ("pdf", b"%PDF", "image/png")])
def test_figure_formats_and_resolution(two_bundles: list[Path], tmp_path: Path, fmt: str,
                                       magic: bytes, embedded: str) -> None:
    out = tmp_path / "r.html"
    result = CliRunner().invoke(cli, ["report", *map(str, two_bundles), "-o", str(out),
                                      "--format", fmt, "--dpi", "60"])
    assert result.exit_code == 0, result.output
    files = sorted((tmp_path / "r_figures").iterdir())
    assert files and all(f.suffix == f".{fmt}" and f.read_bytes().startswith(magic)
                         for f in files)
    page = _Page()
    page.feed(out.read_text())
    assert len(page.images) == len(files)
    assert all(i["src"].startswith(f"data:{embedded};base64,") for i in page.images)
    bad = CliRunner().invoke(cli, ["report", *map(str, two_bundles), "-o", str(out),
                                   "--dpi", "5000"])
    assert bad.exit_code == 2 and "--dpi" in bad.stderr


def test_scene_titles_count_the_models_categories(two_bundles: list[Path], tmp_path: Path,
                                                  smoke_log: Path) -> None:
    grid = replay(smoke_log, tmp_path / "grid", model="grid").path
    out = tmp_path / "r.html"
    assert CliRunner().invoke(cli, ["report", str(grid), "-o", str(out)]).exit_code == 0
    page = _Page()
    page.feed(out.read_text())
    with open(grid / "trials.csv") as f:
        import csv
        cells = [int(r["n_categories"]) for r in csv.DictReader(f)]
    captions = [i["alt"] for i in page.images if i.get("class") == "scene"]
    assert len(captions) == len(cells)
    for caption, n in zip(captions, cells, strict=True):
        assert f"{n} categories, drawn as " in caption  # cells, not the merged runs drawn
    # a log without trials: the last evaluation's count
    (grid / "trials.csv").write_text((grid / "trials.csv").read_text().splitlines()[0] + "\n")
    assert CliRunner().invoke(cli, ["report", str(grid), "-o", str(out)]).exit_code == 0
    page = _Page()
    page.feed(out.read_text())
    with open(grid / "timeseries.csv") as f:
        last = int(list(csv.DictReader(f))[-1]["n_categories"])
    captions = [i["alt"] for i in page.images if i.get("class") == "scene"]
    assert captions and f"{last} categories, drawn as " in captions[-1]


def test_figures_are_closed_as_they_are_drawn(two_bundles: list[Path], tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A 10-trial report has dozens of figures: never more than one open (matplotlib warns
    past its limit, and the warnings filter here makes that an error)."""
    import matplotlib

    from pafart_tools.report import build_report

    monkeypatch.setitem(matplotlib.rcParams, "figure.max_open_warning", 1)
    result = build_report(two_bundles, tmp_path / "r.html")
    assert len(result.figures) == 2 * 2 + 2  # two trials per bundle, the two overviews
