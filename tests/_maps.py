"""Shared test helper: small ROS maps (PGM + YAML) written from rows of text."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def write_map(folder: Path, rows: list[str], resolution: float, origin: list[float]) -> Path:
    """A ROS map (PGM + YAML): '#' occupied, '.' free; ``rows`` top row first."""
    pix = np.array([[0 if ch == "#" else 254 for ch in row] for row in rows], dtype=np.uint8)
    (folder / "map.pgm").write_bytes(b"P5\n%d %d\n255\n" % pix.shape[::-1] + pix.tobytes())
    meta = (
        f"image: map.pgm\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    (folder / "map.yaml").write_text(meta)
    return folder / "map.yaml"
