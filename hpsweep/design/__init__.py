"""The design loop (docs/model.md §8): Pareto fronts, sensitivity and the best setting, on common random numbers.

A design file is a sweep file without ``[grid]`` plus ``[design]``. Every candidate is run on the same seeds
(common random numbers), so the optimiser compares paired differences, not noise; each generation (or sample
block) is one batch of the sweep engine's chunks, on local workers. The libraries do the searching: NSGA-II from
pymoo (ask and tell), Sobol (Saltelli sampling, Jansen estimators with bootstrap CIs) and Morris from SALib, Latin
hypercubes from ``scipy.stats.qmc``. What was evaluated is kept batch by batch, so an interrupted design resumes and
gives the same result as an uninterrupted one; the non-dominated set is confirmed on fresh seeds.

The package's rooms: :mod:`.spec` reads and validates design files, :mod:`.evaluator` runs candidates on the sweep
engine, :mod:`.store` keeps the evaluated batches under the results store's folder lock, :mod:`.methods` runs
NSGA-II, Latin hypercubes, Sobol and Morris and confirms the front.
"""

from .evaluator import Evaluator, constraint_values, objective_values
from .methods import PAPER_SETTINGS, DesignResult, non_dominated, run_design
from .spec import (BATCH, DESIGN_KEYS, METHODS, OWN, POOLED, Constraint, Design, DesignError, Objective, Parameter,
                   design_from_dict, load_design, need_libraries)
from .store import DesignStore

__all__ = ["BATCH", "DESIGN_KEYS", "METHODS", "OWN", "PAPER_SETTINGS", "POOLED", "Constraint", "Design", "DesignError",
           "DesignResult", "DesignStore", "Evaluator", "Objective", "Parameter", "constraint_values", "design_from_dict",
           "load_design", "need_libraries", "non_dominated", "objective_values", "run_design"]
