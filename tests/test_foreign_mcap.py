"""`pafart info` on MCAP files that pafart did not write: described like `mcap info`, with how
to import them; a damaged one is one error line."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner
from conftest import one_error_line
from mcap.writer import CompressionType, Writer

from cli.main import cli


def _write(path: Path, indexed: bool = True, laser: bool = True) -> None:
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.LZ4, use_chunking=indexed,
                   use_summary_offsets=indexed, use_statistics=indexed)
        w.start(profile="ros2", library="someone else's recorder")
        scan = w.register_schema("sensor_msgs/msg/LaserScan", "ros2msg", b"")
        odom = w.register_schema("nav_msgs/msg/Odometry", "ros2msg", b"")
        channels = [w.register_channel("/front/scan" if laser else "/imu", "cdr", scan if laser
                                       else odom),
                    w.register_channel("/odom", "cdr", odom)]
        for i in range(40):  # 40 scans at 20 Hz, odometry at 10 Hz
            w.add_message(channels[0], i * 50_000_000, b"\x00" * 8, i * 50_000_000)
            if i % 2 == 0:
                w.add_message(channels[1], i * 50_000_000, b"\x00" * 8, i * 50_000_000)
        w.add_metadata("robot", {"name": "r2"})
        w.finish()


def test_info_describes_a_foreign_mcap_and_says_how_to_import_it(tmp_path: Path) -> None:
    path = tmp_path / "bag.mcap"
    _write(path)
    result = CliRunner().invoke(cli, ["info", str(path)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "not written by pafart" in out and "someone else's recorder" in out
    assert "chunks: " in out and "lz4" in out and "metadata: robot" in out
    assert "/front/scan" in out and "sensor_msgs/msg/LaserScan" in out and "20.00 Hz" in out
    assert f"pafart import rosbag {path} -o LOG.mcap" in out
    data = json.loads(CliRunner().invoke(cli, ["info", str(path), "--json"]).stdout)
    topics = {t["topic"]: t for t in data["topics"]}
    assert topics["/front/scan"]["count"] == 40 and topics["/odom"]["count"] == 20
    assert data["duration_s"] == 1.95 and data["indexed"] and not data["pafart_log"]


def test_info_reads_an_mcap_without_summary_through(tmp_path: Path) -> None:
    path = tmp_path / "stream.mcap"
    _write(path, indexed=False, laser=False)
    result = CliRunner().invoke(cli, ["info", str(path), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert not data["indexed"] and {t["topic"]: t["count"] for t in data["topics"]} == \
        {"/imu": 40, "/odom": 20}
    assert "no sensor_msgs/LaserScan topic" in data["import_hint"]


def test_info_on_a_damaged_foreign_mcap_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "cut.mcap"
    _write(path, indexed=False)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    result = CliRunner().invoke(cli, ["info", str(path)])
    assert result.exit_code == 2
    assert "cut.mcap" in one_error_line(result)
