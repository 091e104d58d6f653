"""The published equations, one function each, in SI units.

Equation numbers refer to the reference paper, "Study on ride quality of a
heavy-duty off-road vehicle with a nonlinear hydropneumatic spring" (see
the paper), as corrected by docs/model.md §1. These are plain numpy
functions for users and tests; the kernel in ``hpsweep.core`` evaluates the
same laws in its own vectorisable form, and the tests check the two agree.
"""

from .damper import damper_force
from .gas_spring import (
    GRAVITY,
    gas_height,
    gas_spring_force,
    gas_spring_stiffness,
    linearised_stiffness,
    static_pressure,
    top_out_deflection,
)
from .road import ISO_8608_ROUGHNESS, road_psd, road_sigma, road_update_coefficients

__all__ = [
    "GRAVITY",
    "ISO_8608_ROUGHNESS",
    "damper_force",
    "gas_height",
    "gas_spring_force",
    "gas_spring_stiffness",
    "linearised_stiffness",
    "road_psd",
    "road_sigma",
    "road_update_coefficients",
    "static_pressure",
    "top_out_deflection",
]
