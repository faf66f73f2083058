# SPDX-License-Identifier: BSD-3-Clause
"""Evaluation: the reference a flight is judged against (:mod:`~dronument.eval.reference`),
evo-style APE and RPE (:mod:`~dronument.eval.evo`), the paper's table per stage with NEES
(:mod:`~dronument.eval.paper_table`), the standard experiments, Dask campaigns, real laser logs,
the demo and the figures. Import the module you need, e.g. ``from dronument.eval import evo``."""
