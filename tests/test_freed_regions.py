"""What a removal frees reaches parti-game (issue 12): map events carry the region the laser
showed free (old box less what remains), and forgetting and merging use it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pafart_tools import mapping
from pafart_tools.geometry import box_minus
from pafart_tools.models import MapEvent
from pafart_tools.planning.partigame import PartiGame
from pafart_tools.record import record
from pafart_tools.sim import load_scenario
from pafart_tools.sim.scenario import Obstacle

DOOR = Path(__file__).parent / "worlds" / "door-seen-partly.toml"

coords = st.integers(0, 12).map(lambda k: k / 4)


def _box(draw_pair):
    (a, b), (c, d) = draw_pair
    return (min(a, b), min(c, d), max(a, b), max(c, d))


boxes = st.tuples(st.tuples(coords, coords), st.tuples(coords, coords)).map(_box)


@settings(max_examples=300, deadline=None)
@given(box=boxes, holes=st.lists(boxes, max_size=3))
def test_box_minus_equals_a_raster(box, holes) -> None:
    """On a lattice finer than the coordinates (closed boxes, segments included): every point
    of the box that no hole covers is in a part, every part lies in the box, and no part
    overlaps a hole's interior (boundaries shared with a hole may stay)."""
    parts = box_minus(box, holes)
    for x0, y0, x1, y1 in parts:  # parts lie in the box and off every hole's interior
        assert box[0] <= x0 <= x1 <= box[2] and box[1] <= y0 <= y1 <= box[3]
        for h in holes:
            assert not (max(x0, h[0]) < min(x1, h[2]) and max(y0, h[1]) < min(y1, h[3]))
    grid = np.linspace(0, 3, 49)  # 1/16 steps: strictly between the 1/4 coordinates too
    for x in grid:
        for y in grid:
            inside = box[0] <= x <= box[2] and box[1] <= y <= box[3]
            covered = any(h[0] <= x <= h[2] and h[1] <= y <= h[3] for h in holes)
            in_parts = any(p[0] <= x <= p[2] and p[1] <= y <= p[3] for p in parts)
            if inside and not covered:
                assert in_parts, (x, y)
            if in_parts:
                assert inside


def test_a_split_frees_the_middle_and_the_pieces_free_nothing() -> None:
    old, keep, new = (1.0, 0.0, 1.0, 3.0), (1.0, 0.0, 1.0, 1.0), (1.0, 2.0, 1.0, 3.0)
    assert box_minus(old, [keep, new]) == [(1.0, 1.0, 1.0, 2.0)]
    assert box_minus(old, [old]) == []


def test_forgetting_by_freed_region_reaches_cells_the_kept_box_misses() -> None:
    """A door's FAR (a segment on its face) split: the pieces at its ends remain, the middle is
    free. Forgetting by the pieces (the old behaviour) keeps the middle's stale outcome."""
    game = PartiGame((0.0, 0.0, 8.0, 4.0), (7.0, 0.5, 7.5, 1.0), 0.1, False, 5)
    kept, new = (3.9, 0.0, 3.9, 0.2), (3.9, 3.8, 3.9, 4.0)
    middle = game.partition.locate(3.9, 2.5)
    other = next(n for n in sorted(game.partition.neighbours(middle))
                 if not any(_meets(game.partition.box(n), r) for r in (kept, new)))
    assert not any(_meets(game.partition.box(middle), r) for r in (kept, new))
    game.outcomes.add(middle, other, middle)  # "stuck" recorded at the door's middle
    game.forget_regions([kept, new], 0.35)
    assert game.outcomes.get(middle, other) == {middle}
    game.forget_regions(box_minus((3.9, 0.0, 3.9, 4.0), [kept, new]), 0.35)
    assert game.outcomes.get(middle, other) == {other}  # optimistic again


def test_door_seen_partly_opens_for_pafartna_only(tmp_path: Path) -> None:
    scenario = load_scenario(DOOR)
    door = next(o for o in scenario.obstacles if o.id == "door")
    events: list[MapEvent] = []
    original = mapping.MapLearner.update

    def recording(self, step, pose):
        out = original(self, step, pose)
        events.extend(out)
        return out

    lengths = {}
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(mapping.MapLearner, "update", recording)
        for model in ("fartna", "pafartna"):  # pafartna's events are the ones kept
            events.clear()
            sc = dataclasses.replace(scenario, navigation=dataclasses.replace(
                scenario.navigation, model=model))
            summary = record(sc, tmp_path / f"{model}.mcap")
            lengths[model] = [t["path_length"] for t in summary.trials]
    near_door = [e for e in events if _meets(e.rect, _grown(door, 0.05))]
    shrinks = [e for e in near_door if e.kind == "shrunk"]
    assert shrinks, "the door should be seen only partly: some of its FARs shrink"
    for e in near_door:
        for region in e.freed:
            assert _meets(region, _grown(door, 0.05))
    assert lengths["pafartna"][1] < 0.6 * lengths["fartna"][1]


def _grown(o: Obstacle, g: float) -> tuple:
    x0, y0, x1, y1 = o.rect
    return (x0 - g, y0 - g, x1 + g, y1 + g)


def _meets(a, b) -> bool:
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]
