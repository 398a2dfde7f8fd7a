"""`pafart sweep`: the cross product on Dask, each row a replay number for number, failures as
rows, --resume, bad arguments refused first, and the cluster path through a real scheduler and
two worker processes."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from conftest import PAFART, one_error_line

from cli.main import cli
from pafart_tools.bundle import TIMING_KEYS
from pafart_tools.logio import LogWriter
from pafart_tools.replay import replay
from pafart_tools.sweep import plan_sweep, sweep

GRID = {"max_far_size": ["0.3", "0.6"]}
MODELS = ["pafartna", "grid"]


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as c:
        yield c


def _metrics(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMING_KEYS}


def test_plan_is_the_cross_product_and_parameters_go_to_the_models_that_have_them(
        smoke_log: Path) -> None:
    runs = plan_sweep([smoke_log], MODELS, {**GRID, "grid_hit": ["0.7", "0.8"]},
                      {"use_ir": "false"})
    assert [(r.model, r.swept) for r in runs] == [
        ("pafartna", {"max_far_size": "0.3"}), ("pafartna", {"max_far_size": "0.6"}),
        ("grid", {"grid_hit": "0.7"}), ("grid", {"grid_hit": "0.8"})]
    assert all(r.settings["use_ir"] == "false" for r in runs)
    assert len({r.name for r in runs}) == 4


def test_every_row_equals_a_single_replay(client, smoke_log: Path, tmp_path: Path) -> None:
    table = sweep([smoke_log], MODELS, tmp_path / "sw", GRID, client=client)
    assert list(table.status) == ["ok"] * 3 and list(table.model) == ["pafartna"] * 2 + ["grid"]
    assert list(table.max_far_size.iloc[:2]) == [0.3, 0.6]
    for _, row in table.iterrows():
        settings = {} if row.model == "grid" else {"max_far_size": row.max_far_size}
        alone = replay(smoke_log, tmp_path / "alone", model=row.model, settings=settings)
        summary = json.loads((Path(row.bundle) / "summary.json").read_text())
        assert _metrics(summary) == _metrics(alone.summary)
        for key, value in _metrics(alone.summary).items():
            assert row[key] == value or (value != value and row[key] != row[key]), key
    on_disk = pd.read_csv(tmp_path / "sw" / "sweep.csv")
    assert list(on_disk.bundle) == list(table.bundle)
    assert json.loads((tmp_path / "sw" / "sweep.json").read_text())["swept"] == ["max_far_size"]


def test_one_worker_or_two_give_the_same_table(client, smoke_log: Path, tmp_path: Path) -> None:
    two = sweep([smoke_log], ["pafartna"], tmp_path / "a", GRID, client=client)
    one = sweep([smoke_log], ["pafartna"], tmp_path / "b", GRID, workers=1)
    drop = [*TIMING_KEYS, "bundle"]
    assert two.drop(columns=drop).equals(one.drop(columns=drop))


def _empty_log(path: Path) -> Path:
    with LogWriter(path, {"world_bounds": [0, 0, 3, 3], "source": "test"}):
        pass
    return path


def test_a_failing_run_is_a_row_and_exit_1(smoke_log: Path, tmp_path: Path) -> None:
    empty = _empty_log(tmp_path / "empty.mcap")
    result = CliRunner().invoke(cli, ["sweep", str(smoke_log), str(empty), "-o",
                                      str(tmp_path / "sw"), "--workers", "2"])
    assert result.exit_code == 1, result.output
    table = pd.read_csv(tmp_path / "sw" / "sweep.csv")
    assert list(table.status) == ["ok", "failed"]
    assert "no laser scans" in table.error.iloc[1]
    assert "failed empty-pafartna: " in result.stderr
    assert (tmp_path / "sw" / "smoke-pafartna" / "summary.json").is_file()
    assert not (tmp_path / "sw" / "empty-pafartna").exists()  # nothing half-written


def test_resume_keeps_what_was_done_with_the_same_parameters(client, smoke_log: Path,
                                                             tmp_path: Path) -> None:
    out = tmp_path / "sw"
    sweep([smoke_log], ["pafartna"], out, GRID, client=client)
    stamp = (out / "smoke-pafartna-max_far_size=0.3" / "summary.json").stat().st_mtime_ns
    again = sweep([smoke_log], ["pafartna"], out, GRID, client=client, resume=True)
    assert list(again.resumed) == [True, True] and list(again.status) == ["ok", "ok"]
    assert (out / "smoke-pafartna-max_far_size=0.3" / "summary.json").stat().st_mtime_ns \
        == stamp
    other = sweep([smoke_log], ["pafartna"], out, GRID, {"alpha": "0.01"}, client=client,
                  resume=True)
    assert list(other.resumed) == [False, False]


@pytest.mark.parametrize(("args", "needle"), [
    (["--grid", "nope=1,2"], "nope: not a parameter of pafartna"),
    (["--grid", "max_far_size"], "write name=v1,v2"),
    (["--grid", "max_far_size=0.3,0.3"], "a value is repeated"),
    (["--grid", "rho=0.5,abc"], "parameter rho = 'abc': not a valid float"),  # not "--set"
    (["--set", "max_far_size=-1"], "max_far_size"),
    (["--model", "nonesuch"], "nonesuch"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
])
def test_bad_arguments_are_refused_before_anything_runs(smoke_log: Path, tmp_path: Path,
                                                        args: list, needle: str) -> None:
    result = CliRunner().invoke(cli, ["sweep", str(smoke_log), "-o", str(tmp_path / "sw"),
                                      *args])
    assert result.exit_code == 2 and needle in one_error_line(result)
    assert not (tmp_path / "sw").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_cluster_path_through_a_scheduler_and_two_workers(smoke_log: Path,
                                                              tmp_path: Path) -> None:
    dask = shutil.which("dask") or str(Path(sys.executable).parent / "dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        time.sleep(2)
        procs += [subprocess.Popen([dask, "worker", address, "--nworkers", "1", "--nthreads",
                                    "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL) for _ in range(2)]
        out = subprocess.run([*PAFART, "sweep", str(smoke_log), "-o", str(tmp_path / "sw"),
                              "--grid", "max_far_size=0.3,0.6", "--scheduler", address],
                             capture_output=True, text=True, timeout=300, check=False)
        assert out.returncode == 0, out.stderr
        table = pd.read_csv(tmp_path / "sw" / "sweep.csv")
        assert list(table.status) == ["ok", "ok"]
        assert "2 runs, 0 failed" in out.stdout
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_no_scheduler_at_the_address_is_one_line(smoke_log: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["sweep", str(smoke_log), "-o", str(tmp_path / "sw"),
                                      "--scheduler", f"tcp://127.0.0.1:{_free_port()}"])
    assert result.exit_code == 2 and "cannot connect" in one_error_line(result)
    assert not (tmp_path / "sw").exists()  # nothing half-made


def test_report_of_a_sweep_draws_each_metric_against_the_swept_parameter(
        client, smoke_log: Path, tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from pafart_tools.report.plots import draw_sweep

    out = tmp_path / "sw"
    table = sweep([smoke_log], ["pafartna", "fartna"], out, {"max_far_size": ["0.3", "0.6"]},
                  client=client)
    result = CliRunner().invoke(cli, ["report", str(out), "-o", str(tmp_path / "r.html")])
    assert result.exit_code == 0, result.output
    page = (tmp_path / "r.html").read_text()
    assert "metrics against max_far_size" in page
    assert page.count('class="scene"') == 2 * 2 * 2  # every run's bundle, two trials each
    fig, axes = plt.subplots(1, 2)
    draw_sweep(axes, table, "max_far_size", ["false_occupied_area", "n_categories"],
               {"pafartna": "C0", "fartna": "C1"})
    for ax, key in zip(axes, ["false_occupied_area", "n_categories"], strict=True):
        lines = {line.get_label(): line for line in ax.get_lines()}
        assert set(lines) == {"pafartna · smoke", "fartna · smoke"}
        for model in ("pafartna", "fartna"):
            rows = table[table.model == model].sort_values("max_far_size")
            x, y = lines[f"{model} · smoke"].get_data()
            assert list(x) == list(rows.max_far_size) and list(y) == list(rows[key])
    plt.close(fig)


def test_interrupting_a_sweep_keeps_finished_bundles_and_no_partials(tmp_path: Path) -> None:
    import signal

    from pafart_tools.bundle import read_bundle
    from pafart_tools.record import record

    log = tmp_path / "exp2.mcap"
    record("exp2-object-removed", log)
    out = tmp_path / "sw"
    process = subprocess.Popen(
        [*PAFART, "sweep", str(log), "-o", str(out), "--workers", "1", "--grid",
         "max_far_size=0.2,0.25,0.3,0.35,0.4,0.5,0.6,0.8"], stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    end = time.monotonic() + 120
    while time.monotonic() < end and not list(out.glob("*/summary.json")):
        time.sleep(0.1)
    assert list(out.glob("*/summary.json")), "no run finished"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert not [p for p in out.rglob("*") if ".partial" in p.name]
    finished = [p for p in out.iterdir() if p.is_dir()]
    assert finished and len(finished) < 8
    for bundle in finished:
        read_bundle(bundle)  # whole, readable
    again = subprocess.run([*PAFART, "sweep", str(log), "-o", str(out), "--workers", "1",
                            "--resume", "--grid", "max_far_size=0.2,0.25,0.3,0.35,0.4,0.5,"
                            "0.6,0.8"], capture_output=True, text=True, timeout=300,
                           check=False)
    assert again.returncode == 0, again.stderr
    assert f"{len(finished)} kept from before" in again.stdout


def test_a_log_a_worker_cannot_see_fails_its_run_clearly(tmp_path: Path) -> None:
    from pafart_tools.sweep import _replay_run

    row = _replay_run(str(tmp_path / "elsewhere.mcap"), str(tmp_path / "b"), "pafartna", {})
    assert row["status"] == "failed" and "not visible on worker" in row["error"]


@pytest.mark.parametrize("damage", ["csv", "json", "columns"])
def test_a_damaged_sweep_directory_is_one_line_for_the_report(client, smoke_log: Path,
                                                              tmp_path: Path, damage: str):
    out = tmp_path / "sw"
    sweep([smoke_log], ["pafartna"], out, {"max_far_size": ["0.3"]}, client=client)
    if damage == "csv":
        (out / "sweep.csv").write_bytes(b'a,"b\n\x00\xff')
    elif damage == "json":
        (out / "sweep.json").write_text("[1, 2")
    else:
        (out / "sweep.csv").write_text("x,y\n1,2\n")
    result = CliRunner().invoke(cli, ["report", str(out), "-o", str(tmp_path / "r.html")])
    assert result.exit_code == 2, result.output
    assert str(out) in one_error_line(result)
