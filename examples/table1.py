"""Table 1 of the paper from Python: three charge pressures on the same seeds, pooled with 95 % CIs.

    python examples/table1.py [OUT_DIR]

The control-variate estimates `hpsweep grid sweeps/pressure.toml` prints (the linear twin's exact mean squares as
controls, docs/model.md §1.6), at these sizes (256 seeds x 120 s there), with the plain ones beside them.
"""

import os
import sys

from hpsweep import make_sweep, run_sweep, summarize
from hpsweep.twin import point_twins

SEEDS = int(os.environ.get("EXAMPLE_SEEDS", "64"))  # trajectories per point
DURATION = float(os.environ.get("EXAMPLE_DURATION", "60"))  # s, warm-up included

sweep = make_sweep(
    "table1", "Table 1 - initial charge pressure",
    road={"iso_class": "D", "speed": "45 km/h"},
    run={"duration": DURATION, "warmup": DURATION / 6, "seeds": SEEDS},
    grid={"model.charge_pressure": ["7 MPa", "5 MPa", "3 MPa"]},
)
out = sys.argv[1] if len(sys.argv) > 1 else "results/example-table1"
rows = run_sweep(sweep, out)  # one row per trajectory; resumable like `hpsweep grid`
table = summarize(rows, ["point", "charge_pressure"], twins=point_twins(sweep.points))  # as the CLI's summary
table["charge_pressure"] /= 1e6
print(table[["charge_pressure", "ok", "ba_rms", "ba_rms_ci", "ba_rms_plain", "ba_rms_plain_ci", "sws_rms",
             "dtd_rms"]].to_string(index=False))
print("units:", {c: rows.attrs["units"][c] for c in ("ba_rms", "sws_rms", "dtd_rms")})
