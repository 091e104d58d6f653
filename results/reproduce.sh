#!/usr/bin/env bash
# Regenerates the committed reproduction of the paper's Tables 1 and 2 (results/pressure, results/damping).
set -euo pipefail
cd "$(dirname "$0")/.."
for sweep in pressure damping; do
  hpsweep grid "sweeps/$sweep.toml" --force
  hpsweep report "results/$sweep" > /dev/null
done
