# SPDX-License-Identifier: BSD-3-Clause
"""The supervisor's state graph: the transition table the C++ step follows, as records, as
Graphviz DOT text, and drawn with matplotlib."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from dronument import _core
from dronument.safety.status import SafetyState


@dataclass(frozen=True)
class SafetyTransition:
    from_state: SafetyState
    to_state: SafetyState
    trigger: str


def transitions() -> tuple[SafetyTransition, ...]:
    """Every transition the supervisor can take, with what takes it."""
    return tuple(
        SafetyTransition(SafetyState(int(t.from_state)), SafetyState(int(t.to_state)), t.trigger)
        for t in _core.safety_transitions()
    )


def transition_graph() -> str:
    """The transition table as Graphviz DOT text (``dot -Tsvg`` draws it)."""
    return _core.safety_transitions_dot()


def write_transition_graph(path: str | Path) -> Path:
    """Write the DOT text to `path`; returns the path."""
    out = Path(path)
    out.write_text(transition_graph())
    return out


def draw_transition_graph(ax: Optional[Any] = None) -> Any:
    """The states on a circle ordered by severity, one arrow per transition, coloured by
    severity; returns the figure (the caller shows or saves it)."""
    import matplotlib.pyplot as plt  # heavy: imported when drawing

    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 8))
    else:
        fig = ax.figure
    states = list(SafetyState)
    angle = {s: math.pi / 2 - 2 * math.pi * i / len(states) for i, s in enumerate(states)}
    where = {s: (math.cos(a), math.sin(a)) for s, a in angle.items()}
    severity = plt.get_cmap("RdYlGn_r")

    def colours(state: SafetyState) -> Any:
        # The operator's state is not a severity: its own colour.
        if state == SafetyState.OPERATOR_CONTROL:
            return "#9ecae1"
        return severity(int(state) / (len(states) - 1))

    for t in transitions():
        (x0, y0), (x1, y1) = where[t.from_state], where[t.to_state]
        ax.annotate(
            "",
            xy=(x1, y1),
            xytext=(x0, y0),
            arrowprops={
                "arrowstyle": "->",
                "color": colours(t.to_state),
                "alpha": 0.5,
                "shrinkA": 18,
                "shrinkB": 18,
                "connectionstyle": "arc3,rad=0.12",
            },
        )
    for s, (x, y) in where.items():
        ax.text(
            x,
            y,
            s.label.replace("_", "\n"),
            ha="center",
            va="center",
            fontsize=9,
            bbox={"boxstyle": "round", "fc": colours(s), "alpha": 0.9},
        )
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("Safety supervisor: states and transitions")
    return fig
