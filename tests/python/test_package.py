# SPDX-License-Identifier: BSD-3-Clause
"""The package's shape: every module imports on its own, imports run one way (no cycles, no
private names across modules), the Python settings mirror the C++ params structs default for
default, and the status enums mirror the C++ ones."""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import asdict, fields, is_dataclass
from pathlib import Path

import dronument
import numpy as np
import pytest
from dronument import _core
from dronument.control import (
    ControlStatus,
    FlightEnd,
    FlightPhase,
    QpStatus,
    RateControllerSettings,
    ReferenceStage,
    So3ControllerSettings,
    TrackerSettings,
)
from dronument.core.settings import native_fields, plain, to_native
from dronument.localization import (
    FusedStatus,
    IcpStatus,
    LocalizerSettings,
    LocalStatus,
    MclStatus,
    PipelineSettings,
    TargetSettings,
    VerticalStatus,
)
from dronument.safety import (
    BatterySettings,
    ClearCondition,
    CommandResult,
    FlightMode,
    MclHealth,
    OperatorCommand,
    SafetyAction,
    SafetyCheck,
    SafetySettings,
    SafetyState,
)
from dronument.sim import ChurchParams, MultirotorSettings, SensorConfig

PACKAGE = Path(dronument.__file__).parent


def modules() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


@pytest.mark.parametrize("module", modules())
def test_each_module_imports_on_its_own(module):
    run = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def module_imports(path: Path) -> tuple[set[str], list[str]]:
    """(dronument modules imported at module level, private names imported from other modules)."""
    tree = ast.parse(path.read_text())
    found, private = set(), []
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dronument"):
            found.add(node.module)
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                if full.replace(".", "/") + ".py" in {str(p) for p in _files()}:
                    found.add(full)
                if alias.name.startswith("_") and alias.name != "_core":
                    private.append(f"{path.name}: {full}")
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("dronument")}
    return found, private


def _files() -> list[Path]:
    return [p.relative_to(PACKAGE.parent) for p in PACKAGE.rglob("*.py")]


def test_imports_run_one_way():
    graph: dict[str, set[str]] = {}
    private: list[str] = []
    known = set(modules())
    for name in known:
        path = PACKAGE.parent / (name.replace(".", "/") + ".py")
        if not path.is_file():
            path = PACKAGE.parent / name.replace(".", "/") / "__init__.py"
        deps, bad = module_imports(path)
        graph[name] = {d for d in deps if d in known and d != name and d != "dronument"}
        private += bad
    assert not private, f"private names imported across modules: {private}"
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        if state.get(node) == 2:
            return
        assert state.get(node) != 1, f"import cycle: {' -> '.join(trail + [node])}"
        state[node] = 1
        for dep in sorted(graph[node]):
            visit(dep, trail + [node])
        state[node] = 2

    for name in sorted(graph):
        visit(name, [])


def comparable(value):
    if isinstance(value, dict):
        return {k: comparable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return tuple(float(v) for v in value)
    return value


SECTIONS = [
    (ChurchParams, _core.ChurchParams, set()),
    (SensorConfig, _core.SensorSuiteParams, set()),
    (LocalizerSettings, _core.GlobalLocalizerParams, set()),
    (TargetSettings, _core.TargetParams, set()),
    (PipelineSettings, _core.PipelineParams, {"global_localizer", "target"}),
    (MultirotorSettings, _core.MultirotorParams, set()),
    (So3ControllerSettings, _core.So3ControllerParams, set()),
    (RateControllerSettings, _core.RateControllerParams, set()),
    (TrackerSettings, _core.TrackerParams, set()),
    (SafetySettings, _core.SafetyParams, set()),
    (BatterySettings, _core.BatteryParams, set()),
]


@pytest.mark.parametrize(
    ("python", "native", "composed"), SECTIONS, ids=[s[0].__name__ for s in SECTIONS]
)
def test_python_and_cpp_defaults_agree(python, native, composed):
    ours = {
        f.name: getattr(python(), f.name)
        for f in fields(python)
        if f.metadata.get("native") is not False
    }
    ours = comparable(plain({k: asdict(v) if is_dataclass(v) else v for k, v in ours.items()}))
    theirs = comparable(native_fields(native()))
    assert set(theirs) - set(ours) == composed, "C++ fields without a Python setting"
    assert ours == {k: v for k, v in theirs.items() if k not in composed}


def test_settings_reach_the_structs_and_bad_values_are_refused():
    s = LocalizerSettings.from_dict(
        {"mcl": {"min_particles": 123, "model": "beam"}, "lidar": {"p_body_m": [1, 2, 3]}}
    )
    native = s.native()
    assert native.mcl.min_particles == 123 and native.mcl.model == _core.ObservationModel.beam
    assert np.array_equal(native.lidar.p_body_m, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"unknown value 'fancy'.*mcl\.model"):
        LocalizerSettings.from_dict({"mcl": {"model": "fancy"}}).native()
    with pytest.raises(ValueError, match=r"LocalizerSettings\.scan_beams"):
        LocalizerSettings.from_dict({"scan_beams": "many"}).native()
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['nope'\] in 'localizer.mcl'"):
        LocalizerSettings.from_dict({"mcl": {"nope": 1}})
    with pytest.raises(ValueError, match="no counterpart"):
        to_native(ChurchParams(), _core.TargetParams())


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [
        (MclStatus, _core.MclStatus),
        (IcpStatus, _core.IcpStatus),
        (LocalStatus, _core.LocalStatus),
        (VerticalStatus, _core.VerticalStatus),
        (FusedStatus, _core.FusedStatus),
        (ControlStatus, _core.ControlStatus),
        (QpStatus, _core.QpStatus),
        (ReferenceStage, _core.ReferenceStage),
        (FlightEnd, _core.FlightEnd),
        (FlightPhase, _core.FlightPhase),
        (SafetyAction, _core.SafetyAction),
        (FlightMode, _core.FlightMode),
        (SafetyState, _core.SafetyState),
        (SafetyCheck, _core.SafetyCheck),
        (MclHealth, _core.MclHealth),
        (OperatorCommand, _core.OperatorCommand),
        (CommandResult, _core.CommandResult),
        (ClearCondition, _core.ClearCondition),
    ],
)
def test_status_enums_mirror_the_cpp_ones(ours, theirs):
    assert {s.label: int(s) for s in ours} == {k: int(v) for k, v in theirs.__members__.items()}
