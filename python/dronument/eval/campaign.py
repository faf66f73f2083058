# SPDX-License-Identifier: BSD-3-Clause
"""Experiment campaigns: many seeded flights over worlds, trials and settings, run in parallel
through Dask, gathered into one table.

A campaign is a spec (YAML or a dict)::

    name: mcl-starts
    kind: global            # "tracking": the paper's trials, full pipeline from the takeoff pose
                            # "global": MCL from an unknown start on random short flights
    worlds: [0, 1]          # procedural church seeds; each world's map comes from its own survey
    trials: [1, 2, 3]       # tracking only
    seeds: 20               # a count (0..19) or a list of seeds
    grid:                   # settings to vary (dotted names of `dronument config`);
                            # every combination runs
      localizer.global_particles: [20000, 100000]

Jobs run on a local cluster of worker processes by default, or on the Dask scheduler at an
address (``tcp://host:8786``) to scale out; each world's map is prepared once, as a task of its
own, and shipped to the jobs that need it. The same spec and seeds give the same table."""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
from tqdm.auto import tqdm

PathLike = Union[str, Path]
KINDS = ("tracking", "global")


@dataclass(frozen=True)
class CampaignSpec:
    """What to run: every (world, trial, seed, settings) combination is one job."""

    name: str = "campaign"
    kind: str = "tracking"
    worlds: tuple[int, ...] = (0,)
    trials: tuple[int, ...] = (1, 2, 3)
    seeds: tuple[int, ...] = (3,)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    start: str = "takeoff"  #: tracking: "takeoff" or "global"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"campaign kind must be one of {KINDS}, got {self.kind!r}")
        if self.start not in ("takeoff", "global"):
            raise ValueError(f"start must be 'takeoff' or 'global', got {self.start!r}")
        for name in ("worlds", "trials", "seeds"):
            values = getattr(self, name)
            if isinstance(values, int) and not isinstance(values, bool):
                if values <= 0:
                    raise ValueError(f"'{name}' as a count must be positive, got {values}")
                values = tuple(range(values))
            try:
                values = tuple(int(v) for v in values)
            except (TypeError, ValueError):
                raise ValueError(
                    f"'{name}' must be a count or a list of integers, got {values!r}"
                ) from None
            if not values:
                raise ValueError(f"'{name}' is empty: a campaign needs at least one")
            object.__setattr__(self, name, values)
        if self.kind == "tracking" and any(t not in (1, 2, 3) for t in self.trials):
            raise ValueError(f"trials must be among 1, 2, 3, got {list(self.trials)}")
        if not isinstance(self.grid, dict) or any(
            not isinstance(v, (list, tuple)) or not v for v in self.grid.values()
        ):
            raise ValueError("grid must map setting names to non-empty lists of values")
        from dronument.config import with_overrides

        for (
            combo
        ) in self.combinations():  # every combination must be valid settings before anything runs
            with_overrides(combo)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "CampaignSpec":
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown campaign key(s) {unknown}; known: {sorted(known)}")
        return cls(**data)

    @classmethod
    def load(cls, path: PathLike) -> "CampaignSpec":
        """A spec from a YAML or JSON file."""
        import yaml

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no campaign file at '{path}'")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as error:
            raise ValueError(f"'{path}' is not valid YAML or JSON: {error}") from None
        if not isinstance(data, dict):
            raise ValueError(
                f"'{path}' must hold a mapping (name, kind, worlds, trials, seeds, grid)"
            )
        return cls.from_dict(data)

    def combinations(self) -> list[dict[str, Any]]:
        """Every combination of the grid's values (one empty combination without a grid)."""
        keys = sorted(self.grid)
        return [
            dict(zip(keys, values)) for values in itertools.product(*(self.grid[k] for k in keys))
        ]

    def jobs(self) -> list[dict[str, Any]]:
        trials = self.trials if self.kind == "tracking" else (0,)
        return [
            {"job": i, "world": w, "trial": t, "seed": s, "settings": combo}
            for i, (w, t, s, combo) in enumerate(
                itertools.product(self.worlds, trials, self.seeds, self.combinations())
            )
        ]


def world_map(world_seed: int):
    """A world's localization map, from its simulated survey."""
    from dronument.eval.experiments import church_survey_map
    from dronument.sim.world import ChurchParams, church

    return church_survey_map(church(ChurchParams(seed=world_seed)))


def run_job(spec: CampaignSpec, job: dict[str, Any], lmap) -> dict[str, Any]:
    """One job's table row (a job that raises gives a row with its error)."""
    from dronument.config import with_overrides
    from dronument.eval.experiments import global_start_trial, tracking_trial
    from dronument.sim.world import ChurchParams, church

    row: dict[str, Any] = {
        "job": job["job"],
        "world": job["world"],
        "seed": job["seed"],
        **job["settings"],
    }
    try:
        settings = with_overrides(job["settings"])
        world = church(ChurchParams(seed=job["world"]))
        if spec.kind == "global":
            row.update(global_start_trial(world, lmap, job["seed"], settings["localizer"]))
            return row
        run = tracking_trial(
            world,
            lmap,
            job["trial"],
            flight_seed=job["seed"],
            localizer_seed=job["seed"],
            start=spec.start,
            settings=settings["pipeline"],
            global_settings=settings["localizer"],
            sensors=settings["sensors"],
        )
        m = run.metrics
        row.update(
            {
                "trial": job["trial"],
                "length_m": m.length_m,
                "duration_s": m.duration_s,
                "local_accepted_share": m.extra["local_accepted_share"],
                "realtime_factor": run.realtime_factor,
            }
        )
        for stage, s in m.stages.items():
            for key, value in s.table_dict().items():
                row[f"{stage}.{key}"] = value
    except Exception as error:  # one bad job must not lose the others' results
        row["error"] = f"{type(error).__name__}: {error}"
    return row


@dataclass
class CampaignResult:
    spec: CampaignSpec
    rows: list[dict[str, Any]]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if "error" in r]

    def summary(self) -> list[dict[str, Any]]:
        """One row per settings combination (and trial, for tracking): the success rate of global
        starts, or the median and worst fused errors of tracking runs."""
        keys = sorted(self.spec.grid) + (["trial"] if self.spec.kind == "tracking" else [])
        groups: dict[tuple, list[dict[str, Any]]] = {}
        for row in self.rows:
            if "error" not in row:
                groups.setdefault(tuple(row.get(k) for k in keys), []).append(row)
        out = []
        for group, rows in groups.items():
            entry: dict[str, Any] = dict(zip(keys, group))
            entry["runs"] = len(rows)
            if self.spec.kind == "global":
                entry["success_rate"] = float(np.mean([r["success"] for r in rows]))
                times = [r["converged_after_s"] for r in rows if r["converged_after_s"] is not None]
                entry["median_converged_after_s"] = float(np.median(times)) if times else None
            else:
                for key in (
                    "fused.rmse_translation_m",
                    "fused.rmse_yaw_deg",
                    "fused.max_translation_error_m",
                    "fused.max_yaw_error_deg",
                ):
                    values = [r[key] for r in rows if key in r]
                    if values:
                        entry[f"median {key}"] = float(np.median(values))
                        entry[f"worst {key}"] = float(np.max(values))
                entry["median realtime_factor"] = float(
                    np.median([r["realtime_factor"] for r in rows])
                )
            out.append(entry)
        return out

    def save(self, folder: PathLike) -> dict[str, Path]:
        """campaign.json (spec, rows, summary), results.csv (one row per job), summary.csv and a
        figure."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {
            "json": folder / "campaign.json",
            "csv": folder / "results.csv",
            "summary": folder / "summary.csv",
            "figure": folder / "campaign.png",
        }
        paths["json"].write_text(
            json.dumps(
                {"spec": asdict(self.spec), "rows": self.rows, "summary": self.summary()},
                indent=2,
                default=_json_default,
            )
        )
        _write_csv(paths["csv"], self.rows)
        _write_csv(paths["summary"], self.summary())
        import matplotlib.pyplot as plt

        fig = self.figure()
        fig.savefig(paths["figure"], dpi=100)
        plt.close(fig)
        return paths

    def figure(self):
        """Global starts: success rate per settings combination. Tracking: fused RMSE per run
        (dots) and its median (bars) per trial and combination."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        summary = self.summary()
        labels = [
            ", ".join(f"{k.split('.')[-1]}={e[k]}" for k in sorted(self.spec.grid)) or "defaults"
            for e in summary
        ]
        fig, ax = plt.subplots(
            figsize=(max(6.0, 1.2 * len(summary) + 3), 4.5), constrained_layout=True
        )
        x = np.arange(len(summary))
        if self.spec.kind == "global":
            rates = [e["success_rate"] for e in summary]
            ax.bar(x, rates, color="tab:green")
            for xi, e in zip(x, summary):
                ax.text(
                    xi,
                    e["success_rate"] + 0.02,
                    f"{e['success_rate']:.0%} of {e['runs']}",
                    ha="center",
                    fontsize=9,
                )
            ax.set_ylim(0, 1.1)
            ax.set_ylabel("global localization success rate")
        else:
            labels = [
                f"trial {e['trial']}" + (f"\n{lab}" if self.spec.grid else "")
                for e, lab in zip(summary, labels)
            ]
            for xi, e in zip(x, summary):
                values = [
                    r["fused.rmse_translation_m"]
                    for r in self.rows
                    if "error" not in r
                    and all(r.get(k) == e[k] for k in sorted(self.spec.grid) + ["trial"])
                ]
                ax.bar(xi, np.median(values), color="tab:red", alpha=0.4)
                ax.plot(np.full(len(values), xi), values, "k.", ms=5)
            ax.set_ylabel("fused RMSE translation [m]")
        ax.set_xticks(x)
        ax.set_xticklabels(labels, fontsize=8)
        ax.set_title(
            f"Campaign '{self.spec.name}': {len(self.rows)} runs over {len(self.spec.worlds)} "
            "world(s)" + (f", {len(self.failed)} failed" if self.failed else "")
        )
        ax.grid(True, axis="y", alpha=0.3)
        return fig


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {
                    k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
                    for k, v in row.items()
                }
            )


def local_cluster(workers: int) -> Any:
    """A local Dask cluster of `workers` single-threaded processes, quiet (no dashboards, only
    errors logged): what the campaigns run on unless given a scheduler."""
    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        worker_dashboard_address=None,
        silence_logs=logging.ERROR,
    )


def run_campaign(
    spec: CampaignSpec,
    scheduler: Optional[str] = None,
    workers: int = 2,
    progress: bool = True,
    output: Optional[PathLike] = None,
) -> CampaignResult:
    """Run every job of `spec` on a Dask cluster: a local one of `workers` single-threaded
    processes, or the scheduler at `scheduler`. Rows come back in job order."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ImportError("campaigns need Dask: pip install 'dask[distributed]'") from None
    if scheduler is None and workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    jobs = spec.jobs()
    cluster = local_cluster(workers) if scheduler is None else None
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            maps = {w: client.submit(world_map, w, key=f"map-world-{w}") for w in spec.worlds}
            futures = [
                client.submit(
                    run_job, spec, job, maps[job["world"]], key=f"{spec.name}-job-{job['job']}"
                )
                for job in jobs
            ]
            rows = []
            for future in tqdm(
                as_completed(futures),
                total=len(futures),
                desc=spec.name,
                unit="run",
                disable=not progress,
            ):
                rows.append(future.result())
    finally:
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r["job"])
    result = CampaignResult(spec, rows)
    if output is not None:
        result.save(output)
    return result
