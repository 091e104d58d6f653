"""The package version, in a leaf module (the results store records it; ``hpsweep.__version__`` re-exports it)."""

__version__ = "0.4.0"

RESULTS_VERSION = 12
"""Bump when the same sweep would give different numbers: part of the sweep hash, pinned by the golden test.

12: the quarter car's kernels step the linear twin through its exact RK4 map (``x' = x + (M - I) x + N0 r0 + N1 r1``,
24 multiply-adds, instead of four rate evaluations) and let a failed trajectory run on unused instead of freezing it
at zero (its metrics were and are NaN) with no selects on the sums (docs/benchmarks.md): the quarter car's columns
move in the last bits (1-2 ulp in BA/SWS/DTD, ~1e-13 relative in the twin_* columns; float32's twin_* by ~5e-7
relative, the float64 map rounded), statuses unchanged; the pitch plane and the whole vehicle bit for bit;
11: the semi-active hybrid demands each component under its own condition (docs/model.md §7, §11) instead of summing
them before the valve's clip (which at hybrid_weight 0.5 was the passive linear damper -(c/2) v): "hybrid" points move;
skyhook, groundhook, active and passive points unchanged bit for bit, as are the new strut keys at their defaults;
10: the pitch-plane vehicle integrates its linear twin (twin_* columns at the seat, twin_pitch_ms, per-axle twin
columns) and its summaries, limits and design objectives are control-variate estimates; every v9 column unchanged bit
for bit; the quarter car twin's exact W_k mean square moves by about 1e-11 relative (one RK4 map for both models);
9: the float32 kernels integrate the linear twin too (their twin_* columns have values instead of NaN); every other
v8 column unchanged bit for bit; 8: the linear twin's W_k and absorbed-power columns (twin_wk_ms, twin_ap_ms); the absorbed-power filter's first-order
section gets its own bilinear transform (absorbed_power moves by rounding); every other v7 column unchanged bit for bit;
7: the controlled strut's columns (valve_scale_mean, damper_power, actuator_power, actuator_force_rms) and the linear
twin's (twin_ba_ms, twin_sws_ms, twin_dtd_ms); every v6 column unchanged bit for bit; 6: peak_accel column and the deterministic road; 5: equilibrium start, the strut law with its physical limits, new columns; 4: Philox noise, comfort columns.
"""
