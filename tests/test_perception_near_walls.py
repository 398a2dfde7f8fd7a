"""Removal perception where it is easiest to get wrong (issue 13): boxes close in front of
walls, seen with a wide, long laser that sees the wall right behind them. A removal test that
counted returns a little behind a FAR as "still there" (the 0.3 m mutant of `slice_is_free`)
keeps the boxes' FARs here: rejection 0.95 -> 0.79 on the shipped seed."""

from __future__ import annotations

from pathlib import Path

from pafart_tools.record import record
from pafart_tools.replay import replay


def test_boxes_in_front_of_walls_are_removed(tmp_path: Path) -> None:
    log = tmp_path / "obw.mcap"
    record("object-before-wall", log)
    pa = replay(log, tmp_path / "pa", pose="truth").summary
    fa = replay(log, tmp_path / "fa", model="fartna", pose="truth").summary
    assert pa["rejection"] >= 0.9 and pa["preservation"] >= 0.99
    assert pa["false_occupied_area"] < 0.5 * fa["false_occupied_area"]
    assert fa["rejection"] == 0.0  # FARTNA removes nothing: the world does remove the boxes
