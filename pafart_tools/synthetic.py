"""Synthetic input streams in [0, 1]^2 for tests and benchmarks.

``wall_stream`` imitates what a laser sees in a room: short runs of consecutive hits along wall
segments, scan after scan, with range noise across the wall.
"""

from __future__ import annotations

import numpy as np

__all__ = ["wall_segments", "wall_stream"]


def wall_segments(n_walls: int, rng: np.random.Generator) -> np.ndarray:
    """(n_walls, 2, 2) segment end points: the room's four walls, then random inner walls."""
    border = np.array(
        [
            [[0.02, 0.02], [0.98, 0.02]],
            [[0.98, 0.02], [0.98, 0.98]],
            [[0.98, 0.98], [0.02, 0.98]],
            [[0.02, 0.98], [0.02, 0.02]],
        ]
    )
    inner = max(n_walls - 4, 0)
    start = rng.uniform(0.05, 0.95, size=(inner, 2))
    angle = rng.choice([0.0, np.pi / 2, rng.uniform(0, np.pi)], size=inner)
    length = rng.uniform(0.05, 0.4, size=inner)
    end = np.clip(start + length[:, None] * np.stack([np.cos(angle), np.sin(angle)], 1), 0.03, 0.97)
    return np.concatenate([border, np.stack([start, end], 1)])[:n_walls]


def wall_stream(
    n_points: int,
    rng: np.random.Generator,
    *,
    n_walls: int = 24,
    beams: int = 30,
    spacing: float = 0.002,
    noise: float = 0.001,
) -> np.ndarray:
    """(n_points, 2) hits along walls, ``beams`` consecutive hits per simulated scan."""
    walls = wall_segments(n_walls, rng)
    n_scans = -(-n_points // beams)
    which = rng.integers(0, len(walls), size=n_scans)
    a, b = walls[which, 0], walls[which, 1]
    length = np.linalg.norm(b - a, axis=1)
    direction = (b - a) / length[:, None]
    normal = np.stack([-direction[:, 1], direction[:, 0]], 1)
    offset = rng.uniform(0, 1, size=n_scans) * length
    along = offset[:, None] + spacing * np.arange(beams)[None, :]
    along = np.minimum(along, length[:, None])
    across = rng.normal(0.0, noise, size=(n_scans, beams))
    points = a[:, None, :] + along[..., None] * direction[:, None, :] + across[..., None] * normal[
        :, None, :
    ]
    return np.clip(points.reshape(-1, 2)[:n_points], 0.0, 1.0)
