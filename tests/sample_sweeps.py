"""Small sweep files shared by the tests (a module beside them: pytest puts tests/ on sys.path)."""

# 2 charge pressures x 2 classes, 40 seeds of 2 s: a second of work.
SMALL = """
name = "small"
[run]
duration = 2.0
warmup = 1.0
seeds = 40
[grid]
"model.charge_pressure" = [7.0e6, 4.0e6]
"road.iso_class" = ["C", "E"]
"""
# 2 points x 64 seeds: 2 chunks of 2 points x 32 seeds (the store tests count parts).
TWO_POINTS = SMALL.replace("seeds = 40", "seeds = 64").replace('"road.iso_class" = ["C", "E"]\n', "")
