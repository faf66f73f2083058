# SPDX-License-Identifier: BSD-3-Clause
"""Text clouds (XYZ, TXT, CSV, PTS): x y z [intensity] [r g b] per line, any common delimiter."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from dronument.io.cloud import Cloud

_TOKEN = r"[-+]?((\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?|nan|inf)"
_NUMBER = re.compile(rf"^[\s,;]*{_TOKEN}([\s,;]+{_TOKEN})*[\s,;]*$", re.IGNORECASE)


def read(path: Path) -> Cloud:
    with open(path, "r", errors="replace") as f:
        lines = f.read().splitlines()
    # Skip header lines (column names, a PTS point count) until rows of at least 3 numbers.
    start = 0
    while start < len(lines) and not (
        _NUMBER.match(lines[start]) and len(re.split(r"[\s,;]+", lines[start].strip(" ,;"))) >= 3
    ):
        start += 1
        if start > 50:
            raise ValueError(f"'{path}' has no rows of x y z numbers in its first lines")
    rows = [ln for ln in lines[start:] if ln.strip()]
    if not rows:
        raise ValueError(f"'{path}' has no rows of x y z numbers")
    width = len(re.split(r"[\s,;]+", rows[0].strip(" ,;")))
    try:
        table = np.array([re.split(r"[\s,;]+", ln.strip(" ,;")) for ln in rows], dtype=np.float64)
    except ValueError:
        raise ValueError(
            f"'{path}': rows differ in length or hold non-numbers (expected {width} columns)"
        ) from None
    if table.ndim != 2 or table.shape[1] < 3:
        raise ValueError(f"'{path}': each row needs at least x y z")
    points = table[:, :3]
    intensity = table[:, 3].astype(np.float32) if table.shape[1] in (4, 7) else None
    colour = table[:, -3:].clip(0, 255).astype(np.uint8) if table.shape[1] in (6, 7) else None
    return Cloud(points=points, intensity=intensity, colour=colour, source=str(path))
