# SPDX-License-Identifier: BSD-3-Clause
"""The fuzz corpus replayed: every seed and every input that ever failed a reader (kept in
fuzz/regressions/) loads, or raises ValueError, FileNotFoundError or TypeError naming the file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "fuzz"))

import targets  # noqa: E402


def _inputs() -> list[tuple[str, Path]]:
    found = []
    for base in (targets.CORPUS, targets.REGRESSIONS):
        for target in sorted(targets.TARGETS):
            found += [(target, p) for p in sorted((base / target).glob("*")) if p.is_file()]
    return found


INPUTS = _inputs()


def test_every_target_has_seeds():
    seeded = {target for target, path in INPUTS if path.parent.parent == targets.CORPUS}
    assert seeded == set(targets.TARGETS)


@pytest.mark.parametrize(
    "target, path", INPUTS, ids=[f"{p.parent.parent.name}/{t}/{p.name}" for t, p in INPUTS]
)
def test_input_loads_or_fails_cleanly(target, path, tmp_path):
    given = targets.input_path(target, path.read_bytes(), tmp_path)
    seed = path.parent.parent == targets.CORPUS
    try:
        targets.TARGETS[target].read(given)
    except BaseException as error:
        assert not seed, f"the seed {path.name} does not load: {type(error).__name__}: {error}"
        assert targets.verdict(error, str(given), target) == "clean", (
            f"{type(error).__name__}: {error}"
        )
