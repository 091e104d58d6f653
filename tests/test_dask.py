"""The Dask executor on a LocalCluster of 2 processes (issue: scale-out)."""

import os
import signal
import subprocess
import sys
import threading
import time

import pandas as pd
import pytest
from typer.testing import CliRunner

from hpsweep.cli import app
from hpsweep.sweep import load_sweep, run_sweep

distributed = pytest.importorskip("dask.distributed")

SWEEP = """
name = "dasky"
[run]
duration = 4.0
warmup = 1.0
seeds = 96
[grid]
"model.charge_pressure" = [7.0e6, 4.0e6]
"road.speed" = [10.0, 15.0]
"""


# The same, for the pitch-plane vehicle with a per-axle grid value (docs/model.md §5).
VEHICLE_SWEEP = SWEEP.replace('name = "dasky"', 'name = "dasky"\n[model]\nvehicle = "pitch_plane"').replace(
    '"model.charge_pressure" = [7.0e6, 4.0e6]', '"model.charge_pressure" = [7.0e6, [7.0e6, 6.0e6, 7.0e6]]')


@pytest.mark.slow
@pytest.mark.parametrize("text", [SWEEP, VEHICLE_SWEEP], ids=["quarter car", "pitch plane"])
def test_dask_and_local_are_bit_identical(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    sweep = load_sweep(path)
    local = run_sweep(sweep, tmp_path / "local", workers=1)
    dask = run_sweep(sweep, tmp_path / "dask", workers=2, executor="dask")
    pd.testing.assert_frame_equal(local, dask, check_exact=True)
    assert len(dask) == 4 * 96


@pytest.mark.slow
def test_a_killed_worker_does_not_lose_the_sweep(tmp_path):
    from dask.distributed import Client, LocalCluster

    path = tmp_path / "s.toml"
    # Chunks of ~0.4 s each (120 s, 4 points x 32 seeds), so the kill lands while one is computed: a shorter sweep
    # could end between two polls.
    path.write_text(SWEEP.replace("duration = 4.0", "duration = 120.0"))
    sweep = load_sweep(path)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one_worker_when_busy():
            # Wait until the first chunk is being computed, then SIGKILL one worker process.
            deadline = time.time() + 60
            while time.time() < deadline:
                if any(client.processing().values()):
                    time.sleep(0.05)
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                    return
                time.sleep(0.005)

        threading.Thread(target=kill_one_worker_when_busy, daemon=True).start()
        result = run_sweep(sweep, tmp_path / "out", workers=2, executor="dask", scheduler=cluster.scheduler_address)
    finally:
        client.close()
        cluster.close()
    assert killed, "the worker was never killed"
    assert len(result) == 4 * 96
    assert not result.duplicated(["point", "seed"]).any()
    reference = run_sweep(sweep, tmp_path / "ref", workers=1)
    pd.testing.assert_frame_equal(result, reference, check_exact=True)


def test_missing_dask_exits_2_with_the_install_command(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    # A child interpreter in which importing dask fails, as on an install without the extra.
    code = (
        "import sys, builtins\n"
        "real = builtins.__import__\n"
        "def fake(name, *a, **k):\n"
        "    if name.split('.')[0] in ('dask', 'distributed'): raise ImportError(name)\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = fake\n"
        "from hpsweep.cli import main\n"
        f"main(['grid', {str(path)!r}, '--executor', 'dask', '--out', {str(tmp_path / 'o')!r}])\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert "pip install 'hpsweep[dask]'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


def test_bad_scheduler_address_is_bad_input(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    result = CliRunner().invoke(app, ["grid", str(path), "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1",
                                      "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    assert "--scheduler" in result.stderr
