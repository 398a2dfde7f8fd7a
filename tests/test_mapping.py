"""The map learner's world boxes, kept row by row as learning and the CD operations change
them: always the network's rectangles in world units, and a map handed out stays as it was."""

from __future__ import annotations

import numpy as np
import pytest

from pafart_tools.logio import open_log
from pafart_tools.mapping import LearnerParams, MapLearner
from pafart_tools.record import record
from pafart_tools.types import Step


@pytest.fixture(scope="module")
def exp2_steps(tmp_path_factory: pytest.TempPathFactory) -> tuple[tuple, list[Step]]:
    log = tmp_path_factory.mktemp("mapping") / "exp2.mcap"
    record("exp2-object-removed", log)
    with open_log(log) as reader:
        bounds = tuple(reader.metadata["world_bounds"])
        return bounds, [r for r in reader.records() if isinstance(r, Step)]


@pytest.mark.parametrize("preserve_order", [False, True])
def test_world_boxes_are_the_rectangles_after_every_step(exp2_steps, preserve_order) -> None:
    """Exp. 2 with odometry: learning grows and creates FARs, removal perception prunes (by
    eq. (6) or (8)), shrinks and splits them; the boxes after each step equal the network's
    rectangles mapped to the world afresh, bit for bit."""
    bounds, steps = exp2_steps
    learner = MapLearner(bounds, LearnerParams(preserve_order=preserve_order))
    kinds: dict[str, int] = {}
    handed_out = []
    for k, step in enumerate(steps):
        for event in learner.update(step, step.odom):
            kinds[event.kind] = kinds.get(event.kind, 0) + 1
        boxes = learner.rects()
        assert np.array_equal(boxes, learner.scaling.rects_to_world(learner.net.rectangles()))
        assert len(learner.far_ids) == len(boxes)
        if k % 100 == 0:
            handed_out.append((boxes, boxes.copy()))
    assert all(np.array_equal(kept, copy) for kept, copy in handed_out)  # left as they were
    assert kinds.get("pruned", 0) > 0 and kinds.get("shrunk", 0) > 0
    assert kinds.get("created", 0) > 0 and kinds.get("grown", 0) > 0
