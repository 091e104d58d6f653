"""A synthetic recovery: measurements made by the model itself at known parameters (on other seeds), then
``hpsweep calibrate``'s fit of those parameters from them (docs/model.md §12).

The paper's quarter car on class D at 45 km/h; the unknowns are the road's roughness and the polytropic exponent;
the "measurements" are the model's pooled BA, SWS and DTD at 7 and 3 MPa at roughness 8e-4 m³ and r = 1.25, from
master seed 99 (the fit runs on master seed 3: other roads). The fit should return both within their 95 % intervals.

    python examples/calibrate_synthetic.py
"""

import os
import tempfile

from hpsweep import Model, Road, Run, simulate
from hpsweep.calibration import calibration_from_dict, run_calibration
from hpsweep.stats import summarize
from hpsweep.twin import twin_of

SEEDS = int(os.environ.get("EXAMPLE_SEEDS", "64"))
DURATION = float(os.environ.get("EXAMPLE_DURATION", "60"))
TRUE = {"road.roughness": 8e-4, "model.polytropic_exponent": 1.25}

run = Run(seeds=SEEDS, duration=DURATION, warmup=DURATION / 6, seed=99)
cases = []
for pressure in (7e6, 3e6):
    model = Model(charge_pressure=pressure, polytropic_exponent=TRUE["model.polytropic_exponent"])
    road = Road(iso_class=None, roughness=TRUE["road.roughness"], speed=12.5)
    rows = simulate(model, road, run)
    rows["point"] = 0
    pooled = summarize(rows, ["point"], twins={0: twin_of(model, road, run).mean_squares}).iloc[0]  # control variates
    cases.append({"model.charge_pressure": pressure, **{m: float(pooled[m]) for m in ("ba_rms", "sws_rms", "dtd_rms")}})

calibration = calibration_from_dict({
    "name": "synthetic", "road": {"speed": 12.5}, "run": {"seeds": SEEDS, "duration": DURATION, "warmup": DURATION / 6},
    "calibrate": {"seed": 3, "case": cases, "uncertainty": {m: "1 %" for m in ("ba_rms", "sws_rms", "dtd_rms")},
                  "space": {"road.roughness": {"low": 2.5e-4, "high": 4.1e-3, "log": True},
                            "model.polytropic_exponent": [1.0, 1.4]}}})
result = run_calibration(calibration, tempfile.mkdtemp(prefix="hpsweep-synthetic-"), landscape=False)
print(f"chi2/dof = {result.summary['chi2_dof']:.2f} on {result.summary['dof']} degrees of freedom")
for row in result.fit.itertuples():
    inside = row.ci_low <= TRUE[row.parameter] <= row.ci_high
    print(f"{row.parameter:28s} true {TRUE[row.parameter]:.4g}  fitted {row.estimate:.4g}  "
          f"95 % CI {row.ci_low:.4g} .. {row.ci_high:.4g}  {'covers the truth' if inside else 'MISSES the truth'}")
