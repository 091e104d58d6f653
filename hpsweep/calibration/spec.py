"""Calibration files (docs/model.md §12): a sweep file without ``[grid]`` plus ``[calibrate]``, parsed and validated
before any run. Every failure is a :class:`CalibrationError` naming the file and the key (exit status 2)."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ..design.spec import POOLED, Design, Parameter, _parse_space, _with_values
from ..metrics import METRIC_UNITS
from ..sweep.spec import SweepError, parse_value, read_tables, sweep_from_dict

CALIBRATE_KEYS = ("seed", "case", "uncertainty", "space", "predict")
OWN = ("_calibration.json", "_evaluations", "_report", "fit.parquet", "cases.parquet", "predictions.parquet",
       "landscape.parquet")


class CalibrationError(SweepError):
    """Bad calibration input: one message naming the file and the key."""


@dataclass(frozen=True)
class Case:
    """One operating point: its keys (``{"model.charge_pressure": "7 MPa"}``, over the file's tables) and its measured
    pooled metrics ``{metric: SI value}`` (none for a prediction without measurements)."""

    keys: dict
    measured: dict

    @property
    def label(self) -> str:
        return ", ".join(f"{k.split('.', 1)[1]} = {v}" for k, v in self.keys.items()) or "the file's point"


@dataclass(frozen=True)
class Uncertainty:
    """A measurement's 1-sigma: ``relative`` (a fraction of the value) or ``absolute`` [SI]."""

    relative: float = 0.0
    absolute: float = 0.0

    def sigma(self, value: float) -> float:
        return abs(value) * self.relative + self.absolute


@dataclass(frozen=True)
class Calibration:
    file: str
    name: str
    title: str
    base: dict  # the sweep tables ([model], [road], [run]) as parsed
    space: tuple[Parameter, ...]
    cases: tuple[Case, ...]
    predictions: tuple[Case, ...]
    uncertainty: dict  # metric -> Uncertainty
    seed: int

    @functools.cached_property
    def sweep(self):
        return sweep_from_dict(self.base, self.file)

    @property
    def seeds(self) -> int:
        return self.sweep.seeds

    @functools.cached_property
    def hash(self) -> str:
        blob = json.dumps({"base": self.sweep.hash, "space": [dataclasses.astuple(p) for p in self.space],
                           "cases": [[c.keys, c.measured] for c in self.cases],
                           "predict": [[c.keys, c.measured] for c in self.predictions],
                           "uncertainty": {k: dataclasses.astuple(u) for k, u in self.uncertainty.items()},
                           "seed": self.seed}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @functools.cached_property
    def design(self) -> Design:
        """The design the evaluator of :mod:`hpsweep.design` runs (the space, no objectives): its batches are the
        sweep engine's, on the same seeds for every trial parameter vector."""
        return Design(self.file, self.name, self.title, self.base, self.space, "lhs", (), (), 1, 1, self.seed, 1,
                      (1.0, 40.0))

    @property
    def metrics(self) -> list[str]:
        """The measured metrics, in the order of their first appearance."""
        out = []
        for case in self.cases:
            out += [m for m in case.measured if m not in out]
        return out


def load_calibration(path: str | Path, settings=()) -> Calibration:
    """Read and validate a calibration file (docs/model.md §12); ``settings``: the command line's ``--set``."""
    file = str(path)
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{file}: no such calibration file")
    return calibration_from_dict(read_tables(path, settings, CalibrationError), file)


def calibration_from_dict(data: dict, file: str = "<calibration>") -> Calibration:
    data = dict(data)
    if "grid" in data:
        raise CalibrationError(f"{file}: [grid] is not allowed in a calibration file: the cases are its points "
                               "([[calibrate.case]])")
    table = data.pop("calibrate", None)
    if not isinstance(table, dict):
        raise CalibrationError(f"{file}: no [calibrate] table; a calibration file is a sweep file plus [calibrate] "
                               "(docs/model.md §12)")
    for key in table:
        if key not in CALIBRATE_KEYS:
            raise CalibrationError(f"{file}: unknown key calibrate.{key}; allowed: {', '.join(CALIBRATE_KEYS)}")
    seed = table.get("seed", 0)
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise CalibrationError(f"{file}: calibrate.seed = {seed!r}: must be an integer >= 0")
    try:
        space = _parse_space(file, data, table.get("space"))
    except SweepError as e:
        raise CalibrationError(str(e).replace("design.space", "calibrate.space").replace("[design.space]",
                                                                                         "[calibrate.space]")) from None
    base = _with_values(data, {p.key: p.low for p in space})
    try:
        sweep_from_dict(base, file)
    except SweepError as e:
        raise CalibrationError(str(e)) from None
    raw_cases = table.get("case")
    if not isinstance(raw_cases, list) or not raw_cases:
        raise CalibrationError(f"{file}: [[calibrate.case]] is required: one table per operating point with its keys "
                               "and its measured metrics")
    cases = tuple(_parse_case(file, f"calibrate.case[{i}]", c, base, space, True) for i, c in enumerate(raw_cases))
    raw_predict = table.get("predict", [])
    if not isinstance(raw_predict, list):
        raise CalibrationError(f"{file}: calibrate.predict must be an array of tables ([[calibrate.predict]])")
    predictions = tuple(_parse_case(file, f"calibrate.predict[{i}]", c, base, space, False)
                        for i, c in enumerate(raw_predict))
    metrics = {m for c in cases for m in c.measured}
    uncertainty = _parse_uncertainty(file, table.get("uncertainty", {}), metrics)
    n_res = sum(len(c.measured) for c in cases)
    if n_res < len(space):
        raise CalibrationError(f"{file}: {n_res} measured values for {len(space)} parameters in [calibrate.space]: "
                               "a least-squares fit needs at least as many measurements as unknowns")
    name = data.get("name", Path(file).stem)
    return Calibration(file, name, data.get("title", name), base, space, cases, predictions, uncertainty, seed)


def _parse_case(file, where, case, base, space, needs_metrics) -> Case:
    if not isinstance(case, dict):
        raise CalibrationError(f"{file}: {where} must be a table of keys and measured metrics")
    keys, measured = {}, {}
    designed = {p.key for p in space}
    for key, value in case.items():
        if "." in key:
            if key in designed:
                raise CalibrationError(f"{file}: {where}.{key!r}: is an unknown of [calibrate.space]; a case cannot "
                                       "fix it")
            keys[key] = value
        else:
            if key not in POOLED:
                close = [m for m in POOLED if m.startswith(key[:3])]
                raise CalibrationError(f"{file}: {where}.{key} = {value!r}: no such metric"
                                       + (f" (did you mean {close[0]!r}?)" if close else "")
                                       + f"; measured metrics are pooled metric columns: {', '.join(POOLED)}")
            measured[key] = parse_value(file, f"{where}.{key}", value, "float") if METRIC_UNITS.get(key) in (None, "1") \
                else _metric_value(file, f"{where}.{key}", value, METRIC_UNITS[key])
    if needs_metrics and not measured:
        raise CalibrationError(f"{file}: {where} has no measured metric (ba_rms = ..., sws_rms = \"31 mm\", ...)")
    try:
        sweep_from_dict(_with_values(base, keys), file)
    except SweepError as e:
        message = str(e).removeprefix(f"{file}: ")
        raise CalibrationError(f"{file}: {where}: {message}") from None
    return Case(keys, measured)


def _metric_value(file, key, value, unit) -> float:
    """A measured value: a number (SI) or a quantity in the metric's dimension."""
    from ..units import UnitError, to_si

    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise CalibrationError(f"{file}: {key} = {value!r}: must be a number [{unit}] or a quantity such as "
                               f"\"1.2 {unit}\"")
    if isinstance(value, str):
        try:
            return to_si(value, unit)
        except UnitError as e:
            raise CalibrationError(f"{file}: {key} = {value!r}: {e}") from None
    return float(value)


def _parse_uncertainty(file, table, metrics) -> dict:
    if not isinstance(table, dict):
        raise CalibrationError(f"{file}: [calibrate.uncertainty] must be a table: metric = \"2 %\" or an absolute value")
    out = {}
    for metric, value in table.items():
        if metric not in POOLED:
            raise CalibrationError(f"{file}: calibrate.uncertainty.{metric}: no such metric")
        key = f"calibrate.uncertainty.{metric}"
        if isinstance(value, str) and value.strip().endswith("%"):
            try:
                relative = float(value.strip()[:-1]) / 100.0
            except ValueError:
                raise CalibrationError(f"{file}: {key} = {value!r}: a relative uncertainty is a number and %, "
                                       "e.g. \"2 %\"") from None
            out[metric] = Uncertainty(relative=relative)
        else:
            unit = METRIC_UNITS.get(metric, "1")
            out[metric] = Uncertainty(absolute=_metric_value(file, key, value, unit))
        u = out[metric]
        if not (u.relative >= 0 and u.absolute >= 0) or (u.relative == 0 and u.absolute == 0):
            raise CalibrationError(f"{file}: {key} = {value!r}: must be > 0")
    for metric in metrics:
        if metric not in out:
            raise CalibrationError(f"{file}: calibrate.uncertainty.{metric} is required: the 1-sigma of the measured "
                                   f"{metric} (\"2 %\" or an absolute value)")
    return out


def case_values(calibration: Calibration, case: Case, unit: list[float]) -> dict:
    """The point of ``case`` at unit coordinates ``unit`` of the space: ``{"section.key": value}``."""
    values = {p.key: p.value(u) for p, u in zip(calibration.space, unit)}
    values.update(case.keys)
    return values
