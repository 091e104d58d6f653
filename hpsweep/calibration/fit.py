"""Weighted least squares of a stochastic ride model on common random numbers (docs/model.md §12).

Every trial parameter vector runs every case on the same seeds (master seed ``[calibrate] seed``), so the misfit
is a smooth function of the parameters and finite differences work; ``scipy.optimize.least_squares`` (trust region
reflective, bounded) works in each parameter's unit coordinate of the space (log where the space says so). Each
evaluation batch (a vector and its finite-difference neighbours, all cases) is one call of the design loop's
evaluator on the sweep engine (local workers or Dask), and is kept in ``DIR/_evaluations/`` by the hash of what it
computed: a resumed or repeated calibration retraces the optimiser's path from the kept batches, bit for bit.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..design.evaluator import Evaluator
from ..design.spec import BOUND_MARGIN
from ..stats import Z95, t95
from ..sweep.executors import resolve_workers
from ..sweep.store import folder_lock, refuse_another_tools_folder
from .spec import OWN, Calibration, CalibrationError, case_values

STEP = 1e-2
"""The forward-difference step in unit coordinates (1 % of each parameter's range): on common random numbers the
Monte Carlo noise is common to both sides, so the step trades only the model's curvature against rounding."""
NEGLIGIBLE = 0.05
"""A parameter whose whole range moves the residuals by less than this (in measurement sigmas, the norm of its
Jacobian column in unit coordinates) is not identified by the targets."""
COLLINEAR = 0.999
"""Two parameters whose estimates correlate beyond this are reported collinear (neither identified)."""


@dataclass
class CalibrationResult:
    fit: "object"  # pandas DataFrame: one row per parameter
    cases: "object"  # one row per case and metric
    predictions: "object"  # one row per predicted case and metric
    summary: dict  # chi2, dof, chi2_dof, evaluations, optimiser status


class _Store:
    """``DIR/_calibration.json`` (the calibration's hash) and ``DIR/_evaluations/<sha>.json`` (a batch's summary rows,
    keyed by the sha256 of the values and seeds it ran), written atomically."""

    def __init__(self, directory: Path, calibration: Calibration):
        self.dir, self.calibration = Path(directory), calibration

    @contextlib.contextmanager
    def opened(self, force: bool = False, wait: bool = False):
        refuse_another_tools_folder(self.dir, "calibrate")
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / "_calibration.json"
        # without a calibration's manifest nothing in the folder is hpsweep's: a file under one of its names too
        others = [p for p in self.dir.iterdir() if p.name != "_lock" and not p.name.startswith(".")
                  and (p.name not in OWN or not manifest.exists())]
        if others and not manifest.exists():
            raise CalibrationError(f"{self.dir}: --out holds files hpsweep did not write ({others[0].name}, ...); "
                                   "choose an empty or new folder")
        with folder_lock(self.dir, wait, what="calibrate", folder="folder") as fd:
            held = json.loads(manifest.read_text()).get("hash") if manifest.exists() else None
            if held is not None and held != self.calibration.hash:
                if not force:
                    raise CalibrationError(f"{self.dir}: holds another calibration (hash {held}); --force replaces it, "
                                           "or choose another --out")
                for path in (self.dir / "_evaluations").glob("*.json"):
                    path.unlink()
            (self.dir / "_evaluations").mkdir(exist_ok=True)
            _atomic(manifest, json.dumps({"hash": self.calibration.hash, "file": self.calibration.file}))
            self.lock_fd = fd
            yield self

    def get(self, key: str):
        path = self.dir / "_evaluations" / f"{key}.json"
        if not path.is_file():
            return None
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return record["rows"] if record.get("key") == key else None

    def put(self, key: str, rows) -> None:
        _atomic(self.dir / "_evaluations" / f"{key}.json", json.dumps({"key": key, "rows": rows}, default=float))


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class _Model:
    """The cases' pooled metrics at unit coordinates, evaluated in batches and kept (:class:`_Store`)."""

    def __init__(self, calibration: Calibration, evaluator: Evaluator, store: _Store,
                 on_batch: Callable[[int, bool], None] | None):
        self.c, self.evaluator, self.store, self.on_batch = calibration, evaluator, store, on_batch
        self.memo: dict[tuple, list[dict]] = {}
        self.evaluations = 0

    def rows(self, units: list[np.ndarray], cases) -> list[list[dict]]:
        """For each unit vector, the summary row of every case in ``cases``."""
        todo = [tuple(float(x) for x in u) for u in units]
        values = [case_values(self.c, case, list(u)) for u in todo for case in cases]
        seeds = self.c.seeds
        key = hashlib.sha256(json.dumps({"hash": self.c.hash, "values": values, "seeds": seeds},
                                        sort_keys=True, default=str).encode()).hexdigest()[:24]
        rows = self.store.get(key)
        computed = rows is None
        if computed:
            rows = self.evaluator.evaluate(values, self.c.seed, seeds)
            rows = [{k: (float(v) if isinstance(v, (int, float, np.floating, np.integer)) else v) for k, v in r.items()}
                    for r in rows]
            self.store.put(key, rows)
        self.evaluations += len(todo)
        if self.on_batch is not None:
            self.on_batch(self.evaluations, computed)
        n = len(cases)
        return [rows[i * n:(i + 1) * n] for i in range(len(todo))]


def _neighbours(u: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The forward-difference steps of unit vector ``u`` (``STEP``, inward from a bound so that the step stays in the
    space) and its neighbours ``u + step_i e_i``: the Jacobian's and the predictions' batches."""
    steps = np.where(u + STEP <= 1.0, STEP, -STEP)
    return steps, [u + steps[i] * np.eye(u.size)[i] for i in range(u.size)]


def _values_sigmas(calibration: Calibration, case_rows: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The measured metrics' model values, their Monte Carlo standard errors and the measurements, flattened (case
    by case, metric by metric)."""
    m, se, y = [], [], []
    for case, row in zip(calibration.cases, case_rows):
        for metric, measured in case.measured.items():
            m.append(row.get(metric, math.nan))
            se.append(row.get(metric + "_ci", math.nan) / Z95)
            y.append(measured)
    return np.array(m, dtype=float), np.array(se, dtype=float), np.array(y, dtype=float)


def _sigma(calibration: Calibration) -> np.ndarray:
    return np.array([calibration.uncertainty[metric].sigma(value) for case in calibration.cases
                     for metric, value in case.measured.items()])


def run_calibration(calibration: Calibration, out: str | Path | None = None, *, workers: int | None = None,
                    force: bool = False, wait: bool = False, executor: str = "local", scheduler: str | None = None,
                    on_batch: Callable[[int, bool], None] | None = None, on_compile: Callable[[], None] | None = None,
                    on_warning: Callable[[str], None] | None = None, landscape: bool = True) -> CalibrationResult:
    """Fit ``calibration``'s unknowns to its cases (weighted least squares, docs/model.md §12) into ``out`` (default
    ``results/<name>``): ``fit.parquet``, ``cases.parquet``, ``predictions.parquet`` and ``_calibration.json``'s
    χ², with ``landscape`` the χ² over the first two parameters (``landscape.parquet``, 49 more evaluations);
    resumable (the kept batches are reused)."""
    try:
        from scipy.optimize import least_squares
    except ImportError:
        raise CalibrationError("hpsweep calibrate needs scipy: pip install 'hpsweep[calibrate]'") from None
    import pandas as pd

    from ..design.store import write_output

    out = Path(out) if out is not None else Path("results") / calibration.name
    workers = resolve_workers(workers, on_warning)
    store = _Store(out, calibration)
    sigma_meas = _sigma(calibration)
    p = len(calibration.space)
    with store.opened(force=force, wait=wait), contextlib.closing(
            Evaluator(calibration.design, workers, lock_fd=store.lock_fd, on_compile=on_compile, executor=executor,
                      scheduler=scheduler)) as evaluator:
        model = _Model(calibration, evaluator, store, on_batch)
        cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

        def residuals_at(units):
            """Residuals (model - measured) / sigma at each unit vector (one batch), and their sigmas."""
            out_r = []
            for rows in model.rows(units, calibration.cases):
                m, se, y = _values_sigmas(calibration, rows)
                s = np.sqrt(sigma_meas**2 + se**2)
                out_r.append(((m - y) / s, s))
            return out_r

        def fun(u):
            key = tuple(np.round(u, 15))
            if key not in cache:
                cache[key] = residuals_at([u])[0]
            return cache[key][0]

        def jac(u):
            steps, shifted = _neighbours(u)
            results = residuals_at([u, *shifted])
            base = results[0][0]
            cache.setdefault(tuple(np.round(u, 15)), results[0])
            return np.column_stack([(r - base) / steps[i] for i, (r, _) in enumerate(results[1:])])

        start = np.full(p, 0.5)
        fit = least_squares(fun, start, jac=jac, bounds=(np.zeros(p), np.ones(p)), method="trf", x_scale="jac",
                            xtol=1e-6, ftol=1e-8, gtol=1e-8, max_nfev=60)
        u_hat = fit.x
        r_hat = fun(u_hat)
        J = jac(u_hat)
        n = r_hat.size
        dof = n - p
        chi2 = float(r_hat @ r_hat)
        chi2_dof = chi2 / dof if dof > 0 else math.nan
        scale = chi2_dof if dof > 0 and chi2_dof > 1.0 else 1.0  # a fit worse than the stated uncertainty widens the CIs
        norms = np.linalg.norm(J, axis=0)
        identified = norms >= NEGLIGIBLE
        cov_u = np.full((p, p), np.nan)
        collinear = np.zeros(p, dtype=bool)
        if identified.any():
            idx = np.flatnonzero(identified)
            Ji = J[:, idx]
            info = Ji.T @ Ji
            try:
                ci = np.linalg.inv(info) * scale
            except np.linalg.LinAlgError:
                ci = np.full((idx.size, idx.size), np.inf)
            d = np.sqrt(np.abs(np.diag(ci)))
            with np.errstate(invalid="ignore", divide="ignore"):
                corr = ci / np.outer(d, d)
            for a in range(idx.size):
                for b in range(idx.size):
                    if a != b and not abs(corr[a, b]) < COLLINEAR:
                        collinear[idx[a]] = True
            identified &= ~collinear
            for a, ia in enumerate(idx):
                for b, ib in enumerate(idx):
                    cov_u[ia, ib] = ci[a, b]
        quantile = t95(dof) if scale > 1.0 else Z95
        rows = []
        for i, par in enumerate(calibration.space):
            value = par.value(float(u_hat[i]))
            se_u = math.sqrt(cov_u[i, i]) if identified[i] else math.nan
            slope = (value * (math.log(par.high) - math.log(par.low)) if par.log else par.high - par.low)
            rows.append({"parameter": par.key, "estimate": value, "se": se_u * slope if identified[i] else math.nan,
                         "ci_low": par.value(float(u_hat[i]) - quantile * se_u) if identified[i] else math.nan,
                         "ci_high": par.value(float(u_hat[i]) + quantile * se_u) if identified[i] else math.nan,
                         "at_bound": par.bound_of(value, BOUND_MARGIN), "identified": bool(identified[i]),
                         "collinear": bool(collinear[i]), "sensitivity": float(norms[i])})
        fit_frame = pd.DataFrame(rows)
        m_hat = model.rows([u_hat], calibration.cases)[0]
        m, se, y = _values_sigmas(calibration, m_hat)
        s = np.sqrt(sigma_meas**2 + se**2)
        case_rows, k = [], 0
        for ci_, case in enumerate(calibration.cases):
            for metric, measured in case.measured.items():
                case_rows.append({"case": ci_, "keys": case.label, "metric": metric, "measured": measured,
                                  "fitted": m[k], "fitted_se": se[k], "sigma": s[k], "residual": (m[k] - y[k]) / s[k]})
                k += 1
        cases_frame = pd.DataFrame(case_rows)
        predictions_frame = _predictions(calibration, model, u_hat, cov_u, identified, quantile)
        chi2_map = _landscape(calibration, model, u_hat, sigma_meas) if landscape and p >= 2 else None
        summary = {"hash": calibration.hash, "chi2": chi2, "dof": dof, "chi2_dof": chi2_dof, "ci_scaled": scale > 1.0,
                   "evaluations": model.evaluations, "optimizer": fit.message, "status": int(fit.status),
                   "seeds": calibration.seeds, "seed": calibration.seed}
        write_output(out / "fit.parquet", fit_frame, calibration.hash)
        write_output(out / "cases.parquet", cases_frame, calibration.hash)
        write_output(out / "predictions.parquet", predictions_frame, calibration.hash)
        if chi2_map is not None:
            write_output(out / "landscape.parquet", chi2_map, calibration.hash)
        _atomic(out / "_calibration.json", json.dumps({**summary, "file": calibration.file}, indent=1))
    return CalibrationResult(fit_frame, cases_frame, predictions_frame, summary)


LANDSCAPE = 7
"""Nodes a side of the χ² landscape over the first two parameters (the others at their estimates)."""


def _landscape(calibration: Calibration, model: _Model, u_hat, sigma_meas):
    """χ² over a ``LANDSCAPE`` x ``LANDSCAPE`` grid of the first two parameters' whole ranges, the others at the fit,
    in one batch: columns the two parameters' values, ``chi2``."""
    import pandas as pd

    nodes = np.linspace(0.0, 1.0, LANDSCAPE)
    units = []
    for a in nodes:
        for b in nodes:
            u = u_hat.copy()
            u[0], u[1] = a, b
            units.append(u)
    rows = []
    for u, case_rows in zip(units, model.rows(units, calibration.cases)):
        m, se, y = _values_sigmas(calibration, case_rows)
        r = (m - y) / np.sqrt(sigma_meas**2 + se**2)
        rows.append({calibration.space[0].key: calibration.space[0].value(float(u[0])),
                     calibration.space[1].key: calibration.space[1].value(float(u[1])), "chi2": float(r @ r)})
    return pd.DataFrame(rows)


def _predictions(calibration: Calibration, model: _Model, u_hat, cov_u, identified, quantile):
    """Each predicted case's metrics at the fit, with a 95 % interval from the identified parameters' covariance
    (the delta method on forward differences) and the Monte Carlo error."""
    import pandas as pd

    cases = calibration.predictions
    columns = ["case", "keys", "metric", "predicted", "ci_low", "ci_high", "measured", "error"]
    if not cases:
        return pd.DataFrame({c: pd.Series(dtype=object if c in ("keys", "metric") else float) for c in columns})
    p = u_hat.size
    steps, shifted = _neighbours(u_hat)
    batches = model.rows([u_hat, *shifted], cases)
    metrics = calibration.metrics
    idx = np.flatnonzero(identified)
    rows = []
    for j, case in enumerate(cases):
        wanted = list(case.measured) or metrics
        for metric in wanted:
            value = batches[0][j].get(metric, math.nan)
            se_mc = batches[0][j].get(metric + "_ci", math.nan) / Z95
            g = np.array([(batches[1 + i][j].get(metric, math.nan) - value) / steps[i] for i in range(p)])
            var = float(g[idx] @ cov_u[np.ix_(idx, idx)] @ g[idx]) if idx.size else 0.0
            half = quantile * math.sqrt(max(var, 0.0) + se_mc**2)
            measured = case.measured.get(metric, math.nan)
            rows.append({"case": j, "keys": case.label, "metric": metric, "predicted": value, "ci_low": value - half,
                         "ci_high": value + half, "measured": measured, "error": value - measured})
    return pd.DataFrame(rows, columns=columns)
