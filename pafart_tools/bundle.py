"""Results bundles: a directory per replay, in the spirit of evo's result files.

    info.json        tool version, git commit when known, log sha256, every parameter, model
    summary.json     one number per metric
    timeseries.csv   the same metrics over log time
    trials.csv       one row per trial
    map.mcap         the map's evolution: /map/fars MarkerArray changes

A bundle is built under a temporary name beside its target and renamed into place whole.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import math
import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .atomic import exchange, temp_dir, writer_lock
from .errors import PafartError
from .inputs import finite_number, is_box, regular_file

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "BUNDLE_FILES",
    "TIMING_KEYS",
    "Bundle",
    "BundleBuilder",
    "BundleError",
    "find_log",
    "json_safe",
    "load_bundles",
    "log_reference",
    "read_bundle",
]

BUNDLE_FORMAT = 1  # info.json's bundle_format; a bundle written before it had none
BUNDLE_FILES = ("info.json", "summary.json", "timeseries.csv", "trials.csv", "map.mcap")
# Measured, not computed: they differ between two replays of the same log.
TIMING_KEYS = ("us_per_point", "us_per_scan", "replay_seconds", "realtime_factor",
               "peak_rss_mb")


class BundleError(PafartError):
    """A bundle is missing, incomplete or malformed."""


@dataclass
class Bundle:
    path: Path
    info: dict[str, Any]
    summary: dict[str, float]
    timeseries: list[dict[str, Any]]
    trials: list[dict[str, Any]]

    @property
    def log_name(self) -> str:
        """The name of the log it was replayed from (the bundle's own for an old one)."""
        return str(self.info.get("log_name", self.path.name))

    @property
    def label(self) -> str:
        return f"{self.info.get('model', '?')}:{self.log_name}"


class BundleBuilder:
    """Write a bundle atomically: files go into a hidden sibling directory until ``commit``."""

    def __init__(self, target: str | Path) -> None:
        self.target = Path(target)
        parent = self.target.parent if str(self.target.parent) else Path(".")
        if self.target.exists() and not self.target.is_dir():
            raise BundleError(f"{self.target}: exists and is not a bundle directory")
        if self.target.is_dir() and any(self.target.iterdir()) \
                and not (self.target / "info.json").is_file():
            raise BundleError(f"{self.target}: is a directory that holds no bundle; refusing "
                              "to replace it (give a new or a bundle's directory)")
        self._lock = contextlib.ExitStack()
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._lock.enter_context(writer_lock(self.target))
            self.tmp = temp_dir(self.target)
        except OSError as exc:
            self._lock.close()
            raise BundleError(f"{self.target}: cannot write here: {exc.strerror or exc}") \
                from None
        except BaseException:
            self._lock.close()
            raise

    def file(self, name: str) -> Path:
        return self.tmp / name

    def write_json(self, name: str, data: dict) -> None:
        self.file(name).write_text(json.dumps(json_safe(data), indent=2, sort_keys=True) + "\n")

    def write_csv(self, name: str, rows: list[dict[str, Any]], columns: list[str]) -> None:
        with open(self.file(name), "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            for row in rows:  # a key that is not a column raises: nothing is dropped silently
                writer.writerow({k: _cell(v) for k, v in row.items()})

    def commit(self) -> Path:
        """Put the bundle in place: swapped with an existing one in one step where Linux can
        (the old one then lies under the temporary name and is removed)."""
        try:
            if not self.target.exists():
                self.tmp.rename(self.target)
            elif exchange(self.tmp, self.target):
                shutil.rmtree(self.tmp, ignore_errors=True)
            else:
                old = self.tmp.with_name(self.tmp.name + "-old.partial")
                self.target.rename(old)
                self.tmp.rename(self.target)
                shutil.rmtree(old, ignore_errors=True)
        finally:
            self._lock.close()
        return self.target

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)
        self._lock.close()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def log_reference(log: str | Path, bundle: str | Path) -> dict[str, str]:
    """How a bundle names its log so that both may move: the absolute path, the path relative
    to the bundle directory, the file name and its sha256 (``info.json``'s ``log*`` keys)."""
    log = Path(os.path.abspath(log))
    return {"log": str(log), "log_relative": os.path.relpath(log, os.path.abspath(bundle)),
            "log_name": log.stem, "log_sha256": file_sha256(log)}


def find_log(bundle: Bundle, candidates: Iterable[str | Path] = ()) -> Path:
    """The bundle's log: at its recorded absolute or relative path, beside the bundle, or among
    ``candidates`` (files the user points at); with a recorded sha256 only a file that has it."""
    info = bundle.info
    recorded = Path(str(info.get("log", "")))
    name = recorded.name
    places = [bundle.path / str(info["log_relative"])] if info.get("log_relative") else []
    places += [recorded, bundle.path / name, bundle.path.parent / name]
    places += [Path(c) for c in candidates]
    want = info.get("log_sha256")
    for place in places:
        if name and place.is_file() and (not want or _sha256_of(place) == want):
            return place
    sha = f" (sha256 {want})" if want else ""
    raise BundleError(f"{bundle.path}: its log {name or '?'}{sha} is not at {recorded} nor "
                      "beside the bundle; point at it with --log PATH")


_HASHES: dict[tuple[str, int, int], str] = {}


def _sha256_of(path: Path) -> str:
    """``file_sha256``, remembered per path, size and mtime (one report checks a log once)."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _HASHES:
        _HASHES[key] = file_sha256(path)
    return _HASHES[key]


def _cell(value: Any) -> Any:
    if hasattr(value, "item"):  # numpy scalars: numpy 2's repr is "np.float64(1.0)"
        value = value.item()
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return "" if value is None else value


def json_safe(value: Any) -> Any:
    """JSON without NaN: NaN and inf become null, numpy scalars Python numbers."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item"):  # numpy scalars
        return json_safe(value.item())
    return value


def _parse(text: str) -> Any:
    if text == "":
        return float("nan")
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(text, text)


_MAX_BUNDLE_FILE = 256 * 1024 * 1024  # a bundle's JSON or CSV larger than this is not ours
# info.json keys that code acts on, and what each must be.
_INFO_TYPES: dict[str, tuple[type, ...]] = {
    "model": (str,), "log": (str,), "log_relative": (str,), "log_name": (str,),
    "log_sha256": (str,), "pose": (str,), "gap": (int, float), "world_bounds": (list,),
    "bundle_format": (int,),
}


def _read_csv(path: Path, numeric: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """Rows as dicts; every row must have the header's fields, and ``numeric`` columns must be
    numbers (or empty)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = []
        for line, row in enumerate(reader, start=2):
            if None in row or None in row.values():
                raise BundleError(f"{path}: line {line} has {'more' if None in row else 'fewer'}"
                                  f" fields than the header")
            parsed = {k: _parse(v) for k, v in row.items()}
            for k in numeric:
                v = parsed.get(k)
                if k in parsed and not (finite_number(v) or
                                        (isinstance(v, float) and math.isnan(v))):  # empty
                    raise BundleError(f"{path}: line {line}: {k} must be a number, got "
                                      f"{str(v)[:30]!r}")
            rows.append(parsed)
        return rows


def _read_json(path: Path) -> Any:
    if path.stat().st_size > _MAX_BUNDLE_FILE:
        raise BundleError(f"{path}: larger than {_MAX_BUNDLE_FILE >> 20} MB; not a bundle file")
    try:
        return json.loads(regular_file(path, BundleError).read_text())
    except RecursionError:
        raise BundleError(f"{path}: nested too deeply") from None
    except (OSError, ValueError) as exc:
        raise BundleError(f"{path}: malformed bundle JSON ({str(exc)[:80]})") from None


def _summary_value(value: Any, key: str, path: Path) -> float:
    if value is None:
        return float("nan")
    if not finite_number(value):
        raise BundleError(f"{path}: {key} must be a finite number or null, got "
                          f"{str(value)[:30]}")
    return value


def read_bundle(path: str | Path) -> Bundle:
    """Read and validate a bundle directory."""
    path = Path(path)
    if not path.is_dir():
        raise BundleError(f"{path}: not a bundle directory")
    missing = [n for n in BUNDLE_FILES[:4] if not (path / n).is_file()]
    if missing:
        raise BundleError(f"{path}: not a complete bundle (missing {', '.join(missing)})")
    info, summary = _read_json(path / "info.json"), _read_json(path / "summary.json")
    if not isinstance(summary, dict) or not isinstance(info, dict):
        raise BundleError(f"{path}: summary.json and info.json must be JSON objects")
    version = info.get("bundle_format", BUNDLE_FORMAT)
    if version != BUNDLE_FORMAT:
        raise BundleError(f"{path}: bundle format {str(version)[:20]!r} is not known to this "
                          f"tool (it reads format {BUNDLE_FORMAT})")
    for key, kinds in _INFO_TYPES.items():
        if info.get(key) is not None and (isinstance(info[key], bool)
                                          or not isinstance(info[key], kinds)):
            raise BundleError(f"{path / 'info.json'}: {key} must be "
                              f"{' or '.join(k.__name__ for k in kinds)}")
    bounds = info.get("world_bounds")
    if bounds is not None and not is_box(bounds):
        raise BundleError(f"{path / 'info.json'}: world_bounds must be a box x0, y0, x1, y1")
    summary = {k: _summary_value(v, k, path / "summary.json") for k, v in summary.items()}
    try:
        timeseries = _read_csv(path / "timeseries.csv", ("t", "n_categories"))
        trials = _read_csv(path / "trials.csv", ("trial", "t_start", "t_end"))
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise BundleError(f"{path}: malformed bundle CSV ({str(exc)[:80]})") from None
    return Bundle(path, info, summary, timeseries, trials)


_LEVELS = ("run", "trial", "evaluation")


def load_bundles(paths: Iterable[str | Path | Bundle], per: str = "run") -> pd.DataFrame:
    """Bundles as one tidy table for pandas: one row per bundle (``per="run"``, the summary
    metrics), per trial (``"trial"``, trials.csv) or per evaluation (``"evaluation"``,
    timeseries.csv). Every row starts with ``bundle`` (its directory), ``label``
    (``model:log``), ``model``, ``log`` (the log's name), ``log_sha256`` and the model's
    parameters (info.json ``params``); a missing value is NaN.

        df = load_bundles(Path("sweep").glob("*/"))
        df.groupby("model").false_occupied_area.mean()
    """
    import pandas as pd

    if per not in _LEVELS:
        raise ValueError(f"per must be one of {', '.join(_LEVELS)}, not {per!r}")
    frames = []
    for item in paths:
        b = item if isinstance(item, Bundle) else read_bundle(item)
        params = b.info.get("params") if isinstance(b.info.get("params"), dict) else {}
        ident = {"bundle": str(b.path), "label": b.label, "model": b.info.get("model"),
                 "log": b.log_name,
                 "log_sha256": b.info.get("log_sha256"), **params}
        rows = {"run": [b.summary], "trial": b.trials, "evaluation": b.timeseries}[per]
        data = pd.DataFrame(rows)
        frame = pd.concat([pd.DataFrame([ident] * len(data), columns=list(ident)), data.drop(
            columns=[c for c in data.columns if c in ident])], axis=1)
        frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=["bundle", "label", "model", "log", "log_sha256"])
    return pd.concat(frames, ignore_index=True, sort=False)
