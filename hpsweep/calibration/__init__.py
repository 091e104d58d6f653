"""Calibration against measurements (docs/model.md §12): ``hpsweep calibrate CAL.toml``."""

from .fit import CalibrationResult, run_calibration  # noqa: F401
from .spec import Calibration, CalibrationError, calibration_from_dict, load_calibration  # noqa: F401
