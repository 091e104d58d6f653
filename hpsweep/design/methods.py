"""The design methods (docs/model.md §8): NSGA-II, Latin hypercubes, Sobol and Morris, and the confirmed front."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..stats import Z95
from ..sweep.executors import resolve_workers
from .evaluator import Evaluator, constraint_values, objective_values
from .spec import BATCH, POOLED, Design, need_libraries
from .store import DesignStore, write_output

@dataclass
class DesignResult:
    evaluations: object  # DataFrame: one row per evaluated candidate
    front: object | None  # DataFrame: the confirmed non-dominated set (nsga2, lhs)
    indices: object | None  # DataFrame: Sobol or Morris indices (sobol, morris)


def run_design(design: Design, out: str | Path | None = None, *, workers: int | None = None, force: bool = False,
               wait: bool = False, executor: str = "local", scheduler: str | None = None,
               on_batch: Callable[[int, int, bool], None] | None = None,
               on_compile: Callable[[], None] | None = None,
               on_warning: Callable[[str], None] | None = None) -> DesignResult:
    """Run ``design`` into ``out`` (default ``results/<name>``): evaluations, the confirmed front or the indices,
    written as Parquet; resumable. Candidates run on local workers or a Dask cluster (``executor``, ``scheduler``:
    as ``hpsweep grid``), with the same results; ``wait``: queue behind another process writing ``out``.
    ``on_batch(done, total, computed)`` reports progress, ``on_warning(message)`` what the user should know (a
    batch that failed its checksum, --workers capped to the CPU cores)."""
    need_libraries()
    out = Path(out) if out is not None else Path("results") / design.name
    workers = resolve_workers(workers, on_warning)
    store = DesignStore(out, design, on_warning)
    with store.opened(force=force, wait=wait), contextlib.closing(
            Evaluator(design, workers, lock_fd=store.lock_fd, on_compile=on_compile, executor=executor,
                      scheduler=scheduler)) as evaluator:
        seed, seeds = design.sweep.seed, design.sweep.seeds
        method = {"nsga2": _nsga2, "lhs": _lhs, "sobol": _sampled, "morris": _sampled}[design.method]
        batches, extra = method(design, store, lambda rows: evaluator(rows, seed, seeds), on_batch)
        evaluations = _evaluations_frame(design, batches)
        front = indices = None
        if design.method in ("nsga2", "lhs"):
            front = _confirm(design, evaluations, evaluator, seed, on_batch, store)
            references = _paper_settings(design, evaluator, seed, store)
            if references is not None:
                references["dominated_by"] = dominated_by(design, references, front)
                write_output(out / "paper_settings.parquet", references, design.hash)
        else:
            indices = extra(evaluations)
        write_output(out / "evaluations.parquet", evaluations, design.hash)
        if front is not None:
            write_output(out / "front.parquet", front, design.hash)
        if indices is not None:
            write_output(out / "indices.parquet", indices, design.hash)
    return DesignResult(evaluations, front, indices)


def _nsga2(design: Design, store: DesignStore, evaluate, on_batch):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator as PymooEvaluator
    from pymoo.core.problem import Problem
    from pymoo.core.termination import NoTermination
    from pymoo.problems.static import StaticProblem

    d = len(design.space)
    problem = Problem(n_var=d, n_obj=len(design.objectives), n_ieq_constr=len(design.constraints), xl=0.0, xu=1.0)
    algorithm = NSGA2(pop_size=design.population)
    algorithm.setup(problem, termination=NoTermination(), seed=design.seed, verbose=False)
    batches = []
    generations = design.budget // design.population
    for g in range(generations):
        population = algorithm.ask()
        unit_rows = np.asarray(population.get("X"), dtype=float)
        rows, computed = store.batch(g, unit_rows, lambda: evaluate(unit_rows))
        population.set("X", unit_rows)  # a reused batch's rows as stored (DesignStore.batch)
        batches.append((g, unit_rows, rows))
        F = objective_values(design, rows)
        kwargs = {"F": F}
        if design.constraints:
            kwargs["G"] = np.where(np.isfinite(constraint_values(design, rows)), constraint_values(design, rows), 1e300)
        PymooEvaluator().eval(StaticProblem(problem, **kwargs), population)
        algorithm.tell(infills=population)
        if on_batch:
            on_batch((g + 1) * design.population, generations * design.population, computed)
    return batches, None


def _lhs(design: Design, store: DesignStore, evaluate, on_batch):
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=len(design.space), seed=design.seed).random(design.budget)
    return _in_batches(design, store, unit, evaluate, on_batch, design.population), None


def _in_batches(design, store, unit, evaluate, on_batch, size):
    batches = []
    for b, start in enumerate(range(0, len(unit), size)):
        rows_u = unit[start:start + size]
        rows, computed = store.batch(b, rows_u, lambda: evaluate(rows_u))
        batches.append((b, rows_u, rows))
        if on_batch:
            on_batch(min(start + size, len(unit)), len(unit), computed)
    return batches


def _salib_problem(design: Design) -> dict:
    # The unit cube (log parameters: their logarithm's range): the indices are of the parameters as sampled.
    return {"num_vars": len(design.space), "names": [p.key for p in design.space], "bounds": [[0.0, 1.0]] * len(design.space)}


def _sampled(design: Design, store: DesignStore, evaluate, on_batch):
    """Sobol (Saltelli's sampling, N (D + 2) evaluations, N a power of two) or Morris (r trajectories of D + 1)."""
    problem = _salib_problem(design)
    d = len(design.space)
    if design.method == "sobol":
        from SALib.sample import sobol as sample

        n = 2 ** int(math.floor(math.log2(design.budget // (d + 2))))
        unit = sample.sample(problem, n, calc_second_order=False, scramble=True, seed=design.seed)
    else:
        from SALib.sample import morris as sample

        unit = sample.sample(problem, design.budget // (d + 1), num_levels=4, seed=design.seed)
    batches = _in_batches(design, store, np.asarray(unit, dtype=float), evaluate, on_batch, BATCH)

    def indices(evaluations):
        import pandas as pd

        X = np.vstack([u for _, u, _ in batches])
        rows = []
        for metric in POOLED:
            if metric.startswith("twin_"):
                continue  # the linear twin's columns are controls of the estimates (docs/model.md §1.6), not ride metrics
            y = evaluations[metric].to_numpy(float)
            if not np.isfinite(y).all() or np.ptp(y) == 0:
                continue  # a metric that does not vary (or failed somewhere) has no indices
            if design.method == "sobol":
                from SALib.analyze import sobol as analyze

                s = analyze.analyze(problem, y, calc_second_order=False, num_resamples=200, seed=design.seed)
                for i, p in enumerate(design.space):
                    rows.append({"metric": metric, "parameter": p.key, "S1": float(s["S1"][i]),
                                 "S1_conf": float(s["S1_conf"][i]), "ST": float(s["ST"][i]),
                                 "ST_conf": float(s["ST_conf"][i])})
            else:
                from SALib.analyze import morris as analyze

                s = analyze.analyze(problem, X, y, num_resamples=200, num_levels=4, seed=design.seed)
                for i, p in enumerate(design.space):
                    rows.append({"metric": metric, "parameter": p.key, "mu_star": float(s["mu_star"][i]),
                                 "mu_star_conf": float(s["mu_star_conf"][i]), "sigma": float(s["sigma"][i])})
        return pd.DataFrame(rows)

    return batches, indices


# The paper's settings (Tables 1-2): charge pressure [Pa] and damping scale (both coefficients).
PAPER_SETTINGS = (("7 MPa, x1", 7e6, 1.0), ("5 MPa, x1", 5e6, 1.0), ("3 MPa, x1", 3e6, 1.0), ("7 MPa, x2", 7e6, 2.0),
                  ("7 MPa, x4", 7e6, 4.0), ("7 MPa, x6", 7e6, 6.0))


def _paper_settings(design: Design, evaluator: Evaluator, seed: int, store: DesignStore):
    """The paper's settings that lie in the design space, on the confirmation seeds (None if none does): where
    Tables 1-2 sit against the front. A damping scale is both coefficient scales where the space has those."""
    import pandas as pd

    space = {p.column: p for p in design.space}
    if "charge_pressure" not in space:
        return None
    rows, labels = [], []
    for label, pressure, scale in PAPER_SETTINGS:
        values = {"charge_pressure": pressure}
        if "damping_scale" in space:
            values["damping_scale"] = scale
        elif "compression_scale" in space and "rebound_scale" in space:
            values.update(compression_scale=scale, rebound_scale=scale)
        elif scale != 1.0:
            continue
        if set(space) != set(values) or not all(space[k].low <= v <= space[k].high for k, v in values.items()):
            continue
        rows.append([space[p.column].unit_of(values[p.column]) for p in design.space])
        labels.append(label)
    if not rows:
        return None
    unit_rows = np.array(rows)
    results, _ = store.batch(9998, unit_rows, lambda: evaluator(unit_rows, seed + 1, design.confirm_seeds))
    records = []
    for label, u, row in zip(labels, unit_rows, results):
        rec = {"setting": label, **{p.column: p.value(float(x)) for p, x in zip(design.space, u)}}
        rec.update({k: v for k, v in _metric_fields(row, "_ci").items() if k not in ("ok", "n")})
        records.append(rec)
    return pd.DataFrame(records)


def dominated_by(design: Design, settings, front) -> list[str]:
    """For each row of ``settings`` (the paper's, on the confirmation seeds), the front settings (also confirmed) that
    are better on every objective by more than both estimates' combined 95 % half-widths, as ``"#3, #4"`` (front rows
    numbered from 1, in the front's order), ``""`` where none is: the dominance claim made from the data."""
    out = []
    for _, r in settings.iterrows():
        hits = []
        if front is not None:
            for k, (_, f) in enumerate(front.iterrows(), start=1):
                if all(o.sense * (r[o.column] - f[o.column]) > float(np.hypot(r[o.column + "_ci"], f[o.column + "_ci"]))
                       for o in design.objectives):
                    hits.append(f"#{k}")
        out.append(", ".join(hits))
    return out


def _metric_fields(row: dict, spread: str) -> dict:
    """The pooled metrics of a summary row (and the limit speed, if searched) with their spread beside each:
    ``"_se"`` (standard error) for evaluations, ``"_ci"`` (95 % half-width) for confirmed settings."""
    divisor = Z95 if spread == "_se" else 1.0
    names = [*POOLED, *(("limit_speed",) if "limit_speed" in row else ())]
    fields = {}
    for name in names:
        fields[name] = row.get(name, float("nan"))
        fields[name + spread] = row.get(name + "_ci", float("nan")) / divisor
    if "limit_speed" in row:
        fields["limit_status"] = row["limit_status"]
    fields["ok"], fields["n"] = row["ok"], row["n"]
    return fields


def _evaluations_frame(design: Design, batches):
    import pandas as pd

    records = []
    for b, unit_rows, rows in batches:
        for u, row in zip(unit_rows, rows):
            rec = {p.column: p.value(float(x)) for p, x in zip(design.space, u)}
            rec.update(_metric_fields(row, "_se"))
            rec["generation"] = b
            rec["feasible"] = all(c.violation(row[c.metric]) <= 0 for c in design.constraints)
            records.append(rec)
    return pd.DataFrame(records)


def at_bound(design: Design, record) -> str:
    """The parameters of a setting that sit at a bound of the design space, ``"compression_scale=high, ..."``
    (``""``: none): there the front is set by the search box, not by the physics (docs/model.md §8)."""
    hits = [f"{p.column}={p.bound_of(float(record[p.column]))}" for p in design.space
            if p.bound_of(float(record[p.column]))]
    return ", ".join(hits)


def non_dominated(F: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``F`` (minimised), by pymoo's sorting."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    return np.asarray(NonDominatedSorting().do(F, only_non_dominated_front=True), dtype=int)


def _confirm(design: Design, evaluations, evaluator: Evaluator, seed: int, on_batch, store: DesignStore):
    """The non-dominated set of the feasible evaluations, re-run on ``confirm_seeds`` fresh seeds (master seed + 1):
    the front reported is not biased by the search's choice of lucky candidates."""
    import pandas as pd

    feasible = evaluations[evaluations["feasible"]].drop_duplicates(subset=design.columns)
    if feasible.empty:
        return pd.DataFrame()
    F = np.column_stack([o.sense * feasible[o.column].to_numpy(float) for o in design.objectives])
    F = np.where(np.isfinite(F), F, 1e300)
    chosen = feasible.iloc[non_dominated(F)].sort_values([design.objectives[0].column]).reset_index(drop=True)
    unit_rows = np.array([[p.unit_of(float(r[p.column])) for p in design.space] for _, r in chosen.iterrows()])
    rows, _ = store.batch(9999, unit_rows, lambda: evaluator(unit_rows, seed + 1, design.confirm_seeds))
    records = []
    for (_, searched), row in zip(chosen.iterrows(), rows):
        rec = {p.column: float(searched[p.column]) for p in design.space}
        rec.update(_metric_fields(row, "_ci"))
        for o in design.objectives:  # how far confirmation moved each objective from its search value
            rec[o.column + "_search"] = float(searched[o.column])
        rec["feasible"] = all(c.violation(row[c.metric]) <= 0 for c in design.constraints)
        rec["at_bound"] = at_bound(design, rec)
        records.append(rec)
    if on_batch:
        on_batch(len(records), len(records), True)
    return pd.DataFrame(records)
