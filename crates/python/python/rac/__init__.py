"""rac: robust adaptive control of industrial arms, from Python.

The Rust library behind it loads a URDF robot, computes its kinematics and rigid-body
dynamics, and runs the closed-loop experiments of ``cargo xtask verify`` (the paper cycle on the
bundled Mitsubishi RV-4F: a pick-and-place with an unknown payload, a perturbed model, sensor
noise and a collision).

>>> import numpy as np, rac
>>> m = rac.Model.from_urdf("models/rv4f.urdf")          # doctest: +SKIP
>>> tau = m.rnea(np.zeros(6), np.zeros(6), np.zeros(6))  # gravity torque   # doctest: +SKIP
>>> out = rac.run(rac.paper_cycle("ra_physical", period=1e-3, seed=1))  # doctest: +SKIP
>>> out["summary"]["rms_mm"], out["series"]["pos_err_mm"].shape          # doctest: +SKIP

Errors raised by the Rust side are ``ValueError`` (bad input, with the Rust message) or
``OSError`` (a URDF file that cannot be found).
"""

from __future__ import annotations

import json
from typing import Any, Dict

from ._rac import Model, PaperEstimator, PayloadEstimator, TaskController, paper_cycle_json, run_json
from .sweeps import (
    monte_carlo,
    monte_carlo_design,
    robustness_table,
    run_sequential,
    sweep,
    tune,
    tune_table,
    write_table,
)

__all__ = [
    "Model",
    "TaskController",
    "PayloadEstimator",
    "PaperEstimator",
    "CONTROLLERS",
    "paper_cycle",
    "run",
    "to_dataframe",
    "sweep",
    "run_sequential",
    "monte_carlo",
    "monte_carlo_design",
    "robustness_table",
    "write_table",
    "tune",
    "tune_table",
]

#: The controllers of the comparison, by the names specs use.
CONTROLLERS = (
    "pd_gravity",
    "computed_torque",
    "ra_nominal",
    "adaptive_only",
    "ra_paper",
    "ra_physical",
    "ra_wrench",
)


def paper_cycle(controller: str = "ra_physical", period: float = 1e-3, seed: int = 1) -> Dict[str, Any]:
    """The spec of one run of the paper cycle, as a plain dict.

    ``controller`` is one of :data:`CONTROLLERS`; ``period`` the control period in seconds
    (1e-3, or the RV-4F's 7.1e-3); ``seed`` seeds every random draw (model error, noise).
    Edit the dict (``payload``, ``noise``, ``collision``, ``preset``, ``uncertainty`` …)
    before passing it to :func:`run`; the fields are those of ``rac_experiment::RunSpec``.
    """
    return json.loads(paper_cycle_json(controller, float(period), int(seed)))


def run(spec: Dict[str, Any]) -> Dict[str, Any]:
    """Runs one closed loop of the paper cycle and returns its result.

    The returned dict has ``spec`` (as run), ``rho`` and ``lambda_g`` (the equal-feedback
    budget per task axis), ``summary`` (RMS and max tool error in mm, orientation error in
    degrees, Eq. 30, saturation, chatter …) and ``series`` (a dict of NumPy arrays: ``t``,
    ``pos_err_mm``, ``rot_err_deg``, ``contact_force`` of length T, and ``q``, ``tau``,
    ``x``, ``x_ref``, ``s`` of shape T × 6). The GIL is released while the run goes, so
    Python threads can run several at once. A result depends only on the spec.
    """
    text, series = run_json(json.dumps(spec))
    out = json.loads(text)
    out["series"] = series
    return out


def to_dataframe(series: Dict[str, Any]):
    """The time series of :func:`run` as a pandas DataFrame (needs pandas): one column per
    scalar series, ``name_0`` … ``name_5`` for the T × 6 ones."""
    import pandas as pd  # optional dependency

    cols = {}
    for name, a in series.items():
        if a.ndim == 1:
            cols[name] = a
        else:
            for k in range(a.shape[1]):
                cols[f"{name}_{k}"] = a[:, k]
    return pd.DataFrame(cols)
