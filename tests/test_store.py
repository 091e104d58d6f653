"""The results store cannot be fooled, and the process tree always ends cleanly (hostile but ordinary actions)."""

import contextlib
import http.server
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest
from typer.testing import CliRunner

from hpsweep import read_results
from hpsweep.cli import app
from hpsweep.sweep import load_sweep, run_sweep
from sample_sweeps import TWO_POINTS

runner = CliRunner()
SMALL = TWO_POINTS
# 2 points x 1024 seeds x 120 s, 32 chunks (about 8 s on 2 cores of the AMD EPYC): long enough to act on mid-run.
LONG = SMALL.replace("duration = 2.0", "duration = 120.0").replace("seeds = 64", "seeds = 1024")


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hpsweep", *map(str, args)], capture_output=True, text=True, timeout=300)


def start(*args, env: dict | None = None) -> subprocess.Popen:
    """The CLI in its own process group (cleaned up by the caller); ``env``: variables added to this one's."""
    return subprocess.Popen([sys.executable, "-m", "hpsweep", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            env=None if env is None else {**os.environ, **env})


@contextlib.contextmanager
def process_group(*args, env: dict | None = None):
    """The CLI started in its own process group, which is SIGKILLed on the way out whatever happened."""
    proc = start(*args, env=env)
    try:
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


def assert_group_ends(pgid: int, timeout: float) -> None:
    deadline = time.time() + timeout
    while group_alive(pgid) and time.time() < deadline:
        time.sleep(0.1)
    assert not group_alive(pgid)


def group_alive(pgid: int) -> list[int]:
    alive = []
    for p in psutil.process_iter(["pid", "status"]):
        try:
            if os.getpgid(p.pid) == pgid and p.info["status"] != psutil.STATUS_ZOMBIE:
                alive.append(p.pid)
        except (ProcessLookupError, psutil.Error):
            pass
    return alive


def wait_for_parts(folder: Path, n: int, timeout: float = 120.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and len(list(folder.glob("part-*.parquet"))) < n:
        time.sleep(0.05)
    assert len(list(folder.glob("part-*.parquet"))) >= n


@pytest.fixture
def finished(tmp_path):
    """A complete results folder of SMALL (2 points x 64 seeds: 2 parts of 2 points x 32 seeds)."""
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    return path, out


# --- a store that verifies -----------------------------------------------------------------------------------


def test_a_copied_part_is_not_counted(finished):
    path, out = finished
    part = sorted(out.glob("part-*.parquet"))[0]
    shutil.copy(part, out / "part-copy (1).parquet")
    result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "part-copy (1).parquet" in result.stderr and "read_results" in result.stderr
    assert "64/64" in result.stdout and "128/64" not in result.stdout
    rows = read_results(out)
    assert len(rows) == 128 and not rows.duplicated(["point", "seed"]).any()
    report = runner.invoke(app, ["report", str(out)])
    assert report.exit_code == 0 and "part-copy (1).parquet" in report.stderr
    summary = pd.read_csv(out / "_report" / "summary.csv")
    assert list(summary["n"]) == [64, 64]


def test_a_part_renamed_to_another_chunk_is_quarantined(finished):
    path, out = finished
    parts = sorted(out.glob("part-*.parquet"))
    parts[1].unlink()
    shutil.copy(parts[0], parts[1])  # right name, wrong content (chunk id in its footer)
    seen = {}
    run_sweep(load_sweep(path), out, workers=1, on_start=lambda total, done: seen.update(done=done),
              on_warning=lambda m: seen.setdefault("warnings", []).append(m))
    assert seen["done"] == 64 and any("holds chunk" in w for w in seen["warnings"])
    assert len(list((out / "_quarantine").iterdir())) == 1
    pd.testing.assert_frame_equal(read_results(out), run_sweep(load_sweep(path), out.parent / "fresh", workers=1),
                                  check_exact=True)


def test_a_truncated_part_is_quarantined_and_recomputed(finished):
    path, out = finished
    part = sorted(out.glob("part-*.parquet"))[1]
    data = part.read_bytes()
    part.write_bytes(data[: len(data) // 2])
    result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "_quarantine" in result.stderr and "unreadable" in result.stderr
    fresh = run_sweep(load_sweep(path), out.parent / "fresh", workers=1)
    pd.testing.assert_frame_equal(read_results(out), fresh, check_exact=True)
    assert runner.invoke(app, ["report", str(out)]).exit_code == 0


def test_stray_files_and_folders_are_ignored_with_a_warning(finished):
    path, out = finished
    (out / "notes.txt").write_text("my notes")
    sim = runner.invoke(app, ["simulate", str(path), "--out", str(out / "traj"), "--duration", "2", "--warmup", "1"])
    assert sim.exit_code == 0, sim.output
    result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "notes.txt" in result.stderr and "traj/" in result.stderr
    report = runner.invoke(app, ["report", str(out)])
    assert report.exit_code == 0, report.output
    assert len(read_results(out)) == 128


def test_a_deleted_or_corrupt_manifest_is_recovered(finished):
    path, out = finished
    (out / "_manifest.json").unlink()
    assert runner.invoke(app, ["report", str(out)]).exit_code == 0  # rebuilt from the parts' footers
    seen = {}
    run_sweep(load_sweep(path), out, workers=1, on_start=lambda total, done: seen.update(total=total, done=done))
    assert seen["done"] == seen["total"] == 128  # resumed, nothing recomputed
    assert json.loads((out / "_manifest.json").read_text())["sweep_hash"] == load_sweep(path).hash
    (out / "_manifest.json").write_text('{"format": "hpsweep-results/2", "sweep_hash": "x"} trailing garbage')
    result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1", "--force"])
    assert result.exit_code == 0, result.output
    assert len(read_results(out)) == 128


def test_a_lost_manifest_is_rebuilt_reading_each_footer_at_most_twice(tmp_path, monkeypatch):
    # Rebuilding the manifest from the parts once read every footer again for each part (O(n²) reads).
    from hpsweep.sweep import store as store_module

    path = write(tmp_path, SMALL.replace("seeds = 64", "seeds = 256"))  # 8 parts
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    (out / "_manifest.json").unlink()
    reads = []
    real = store_module._part_meta
    monkeypatch.setattr(store_module, "_part_meta", lambda p: reads.append(p) or real(p))
    manifest = store_module.ResultStore(out).read_manifest()
    assert manifest["sweep_hash"] == load_sweep(path).hash
    n_parts = len(list(out.glob("part-*.parquet")))
    assert n_parts == 8 and len(reads) <= 2 * n_parts, len(reads)


def test_workers_are_checked_in_one_place_for_every_entry_point(tmp_path):
    # The Python API refuses what the command line refuses (it once took workers=-1 for limit_study silently).
    from hpsweep.limit import Criterion, limit_study
    from hpsweep.sweep import SweepError
    from hpsweep.sweep.executors import default_workers, resolve_workers

    sweep = load_sweep(write(tmp_path, SMALL))
    for bad in (-1, 1.5, True):
        with pytest.raises(SweepError, match="--workers"):
            resolve_workers(bad)
        with pytest.raises(SweepError, match="--workers"):
            limit_study(sweep, Criterion.parse("ba-rms=1"), workers=bad)
        with pytest.raises(SweepError, match="--workers"):
            run_sweep(sweep, tmp_path / "o", workers=bad)
    assert resolve_workers(0) == resolve_workers(None) == default_workers() and resolve_workers(1) == 1


def test_the_manifest_comes_before_the_first_part_and_with_the_lock_let_go(tmp_path):
    # prepare() only decides; the manifest is written just before the first part (a run's workers need not wait for
    # it), so no part is ever on disk without it, and a run that writes no part still leaves it when it lets go.
    from hpsweep.sweep.executors import compute_chunk_result, chunk_columns
    from hpsweep.sweep.runner import tasks_for
    from hpsweep.sweep.store import MANIFEST, ResultStore

    sweep = load_sweep(write(tmp_path, SMALL))
    store = ResultStore(tmp_path / "o")
    with store.locked():
        store.prepare(sweep)
        assert not (store.dir / MANIFEST).exists()
        task = next(tasks_for(sweep))
        store.write_part(task.chunk_id, chunk_columns(task, compute_chunk_result(task)[1]), sweep)
        assert json.loads((store.dir / MANIFEST).read_text())["sweep_hash"] == sweep.hash
    (store.dir / MANIFEST).unlink()
    with store.locked():
        store.prepare(sweep)  # rebuilt from the part; nothing written while the lock is held
        assert not (store.dir / MANIFEST).exists()
    assert json.loads((store.dir / MANIFEST).read_text())["sweep_hash"] == sweep.hash
    assert len(store.read_columns(sweep)["point"]) == task.trajectories  # the part counts


def test_a_folder_of_foreign_files_is_never_deleted(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    path = write(tmp_path, SMALL)
    result = runner.invoke(app, ["grid", str(path), "--out", str(out)])
    assert result.exit_code == 2 and "no hpsweep results" in result.stderr and "thesis.tex" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]
    # --force writes beside what it did not write, says so, and a second --force still keeps it.
    for _ in range(2):
        result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--force", "--workers", "1"])
        assert result.exit_code == 0, result.output
        assert "kept 1 it did not write: thesis.tex" in " ".join(result.stderr.split())
        assert (out / "thesis.tex").read_text() == "precious"


@pytest.mark.parametrize("names", [["part-0.parquet", "part-1.parquet", "part-2.parquet"],
                                   ["part-00000-3f1c-c000.snappy.parquet", "_SUCCESS", ".part-00000.crc"]])
def test_another_tools_parquet_parts_are_never_ours(tmp_path, names):
    # pyarrow's write_dataset and Spark name their files part-*.parquet too: hpsweep tells its own by the footer.
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = tmp_path / "f2"
    out.mkdir()
    for name in names:
        if name.endswith(".parquet"):
            pq.write_table(pa.table({"x": list(range(400))}), out / name)
        else:
            (out / name).write_text("")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    path = write(tmp_path, SMALL)
    refused = runner.invoke(app, ["grid", str(path), "--out", str(out)])
    assert refused.exit_code == 2 and "did not write" in refused.stderr
    assert {p.name for p in out.iterdir()} == set(before)  # not even a lock
    forced = runner.invoke(app, ["grid", str(path), "--out", str(out), "--force", "--workers", "1"])
    assert forced.exit_code == 0, forced.output
    assert {n: (out / n).read_bytes() for n in before} == before
    assert f"kept {len(names)} it did not write" in " ".join(forced.stderr.split())
    assert len(read_results(out)) == 128


def test_the_manifest_stays_small_and_seeds_are_bounded(tmp_path):
    path = write(tmp_path, SMALL.replace("seeds = 64", "seeds = 16000000"))
    sweep = load_sweep(path)
    # Parts sized by work: 16 M seeds of a 2 s run (2 points x 2,000 steps a seed) would be 500,000 parts of 32
    # seeds; the plan takes blocks of 156 x 32 = 4,992 seeds (about 2e7 trajectory-steps each): 3,206 parts.
    assert sweep.plan.seeds_per_chunk == 4992 and len(sweep.plan) == 3206
    assert len(json.dumps(sweep.plan.rule())) < 200
    small = load_sweep(write(tmp_path, SMALL, "small.toml"))
    assert small.plan.seeds_per_chunk == 32 and len(small.plan) == 2  # a plan of few parts is as it always was
    for seeds in ("99999999999999999999", str(2**63 - 1), "16777217"):
        t = time.time()
        result = runner.invoke(app, ["grid", str(write(tmp_path, SMALL)), "--out", str(tmp_path / "o"), "--seeds", seeds])
        assert result.exit_code == 2 and "run.seeds" in result.stderr and time.time() - t < 10
        assert not (tmp_path / "o").exists()


# --- one writer per folder -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_two_concurrent_sweeps_into_one_folder(tmp_path):
    a = write(tmp_path, LONG, "a.toml")
    b = write(tmp_path, LONG.replace("4.0e6", "3.0e6"), "b.toml")
    out = tmp_path / "shared"
    with process_group("grid", a, "--out", out, "--workers", "1") as first:
        wait_for_parts(out, 1)
        t = time.time()
        second = cli("grid", b, "--out", out, "--force", "--workers", "1")
        assert second.returncode == 2 and time.time() - t < 15
        assert f"pid {first.pid}" in second.stderr and "Traceback" not in second.stderr
        assert first.wait(timeout=300) == 0
    rows = read_results(out)
    assert len(rows) == 2 * 1024 and set(rows.charge_pressure) == {7e6, 4e6}
    assert not rows.duplicated(["point", "seed"]).any()
    # --wait queues behind a writer instead of failing; with the folder free it just runs.
    assert cli("grid", a, "--out", out, "--wait", "--workers", "1").returncode == 0


# --- loud failures, ambiguous input, the CLI -----------------------------------------------------------------


def test_failed_trajectories_are_loud(tmp_path):
    # Class H at 100 m/s on a 3 MPa charge: every trajectory bottoms out; at 7 MPa some survive.
    text = ('[road]\niso_class = "H"\nspeed = 100.0\n[run]\nduration = 5.0\nwarmup = 1.0\nseeds = 16\n'
            '[grid]\n"model.charge_pressure" = [3e6]\n')
    result = runner.invoke(app, ["grid", str(write(tmp_path, text)), "--out", str(tmp_path / "o"), "--workers", "1"])
    assert result.exit_code == 1, result.output
    message = " ".join(result.stderr.split())
    assert "all 16 trajectories failed" in message and "bottomed_out" in message
    partial = text.replace("speed = 100.0", "speed = 25.0").replace("[3e6]", "[3e6, 7e6]")
    result = runner.invoke(app, ["grid", str(write(tmp_path, partial, "p.toml")), "--out", str(tmp_path / "p"),
                                 "--workers", "1"])
    message = " ".join(result.stderr.split())
    assert "survivors only" in message
    report = runner.invoke(app, ["report", str(tmp_path / "p")])
    assert "Failed trajectories" in (tmp_path / "p" / "_report" / "report.md").read_text() and report.exit_code == 0


@pytest.mark.parametrize("text, words", [
    ('[model]\ncharge_pressure = 5e6\n[grid]\n"model.charge_pressure" = [7e6, 3e6]\n', ["model.charge_pressure", "one place"]),
    ('[grid]\n"model.damping_scale" = [0.0, -0.0]\n', ["distinct"]),
    ('[grid]\n"model.damping_scale" = [1, 1.0]\n', ["distinct"]),
])
def test_ambiguous_input_is_refused(tmp_path, text, words):
    result = runner.invoke(app, ["grid", str(write(tmp_path, text)), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    for w in words:
        assert w in result.stderr
    assert not (tmp_path / "o").exists()


def test_help_texts_keep_their_brackets_and_there_is_a_version():
    grid = runner.invoke(app, ["grid", "--help"]).output
    assert "[default: results/<name>]" in grid and "[s]" in grid and "--wait" in grid and "<bool>" not in grid
    spring = " ".join(runner.invoke(app, ["spring", "--help"]).output.split())
    assert "[model] (and [spring])" in spring and "[default: the paper's spring]" in spring
    from hpsweep import __version__

    assert runner.invoke(app, ["--version"]).output.strip() == f"hpsweep {__version__}"


def test_bad_paths_are_bad_input(tmp_path):
    path = write(tmp_path, SMALL)
    (tmp_path / "afile").write_text("x")
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "afile" / "sub")])
    assert result.exit_code == 2 and "a part of its path is a file" in result.stderr
    result = runner.invoke(app, ["grid", str(tmp_path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "is a folder, not a sweep file" in result.stderr
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + SMALL.encode())
    assert load_sweep(bom).name == "small"
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--duration", "5"])
    assert result.exit_code == 0 or "grid point" not in result.stderr
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o2"), "--duration", "0.5"])
    assert result.exit_code == 2 and "--duration" in result.stderr and "grid point" not in result.stderr


def test_workers_means_the_same_everywhere(tmp_path):
    path = write(tmp_path, SMALL)
    assert runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]).exit_code == 0
    for command in (["grid", str(path), "--out", str(tmp_path / "x")], ["limit-speed", str(path), "--criterion", "ba-rms=1"]):
        result = runner.invoke(app, [*command, "--workers", "-1"])
        assert result.exit_code == 2 and "--workers" in result.stderr


# --- signals -------------------------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("how", ["double-ctrl-c", "sigterm-to-parent", "one-ctrl-c", "sigterm-to-group"])
def test_interrupts_end_the_whole_process_tree(tmp_path, how):
    path = write(tmp_path, LONG)
    out = tmp_path / "out"
    with process_group("grid", path, "--out", out, "--workers", "2") as proc:
        wait_for_parts(out, 1)
        if how == "double-ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole group
            time.sleep(0.2)
            os.killpg(proc.pid, signal.SIGINT)
        elif how == "one-ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
        elif how == "sigterm-to-group":  # what timeout, systemd or a batch scheduler sends (on 0fe447d: exit 1,
            os.killpg(proc.pid, signal.SIGTERM)  # BrokenProcessPool, the workers killed under the parent)
        else:
            os.kill(proc.pid, signal.SIGTERM)  # the parent alone
        _, err = proc.communicate(timeout=15)
        assert proc.returncode == (143 if how.startswith("sigterm") else 130), err
        assert "Traceback" not in err and "Exception ignored" not in err
        if how != "double-ctrl-c":
            assert "run the same command again" in err
        assert_group_ends(proc.pid, 10)
    # What was saved is kept, bit for bit what an uninterrupted run computes for those chunks; for one way of
    # stopping (the others stop the same parent the same way), a re-run completes it, bit-identical to an
    # uninterrupted run.
    from hpsweep.sweep.executors import compute_chunk
    from hpsweep.sweep.runner import tasks_for

    sweep = load_sweep(path)
    saved = {p.name[len("part-"):-len(".parquet")] for p in out.glob("part-*.parquet")}
    assert saved
    for task in tasks_for(sweep):
        if task.chunk_id in saved:
            _, rows = compute_chunk(task)
            pd.testing.assert_frame_equal(pd.read_parquet(out / f"part-{task.chunk_id}.parquet"), rows,
                                          check_exact=True, check_dtype=False, check_categorical=False)
    if how == "one-ctrl-c":
        assert cli("grid", path, "--out", out, "--workers", "2").returncode == 0
        fresh = run_sweep(sweep, tmp_path / "fresh", workers=2)
        pd.testing.assert_frame_equal(read_results(out), fresh, check_exact=True)


def test_sigkill_of_the_parent_leaves_no_orphan_worker(tmp_path):
    path = write(tmp_path, LONG)
    out = tmp_path / "out"
    with process_group("grid", path, "--out", out, "--workers", "2") as proc:
        wait_for_parts(out, 1)
        workers = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        assert workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.time() + 10
        while any(psutil.pid_exists(w) and psutil.Process(w).status() != psutil.STATUS_ZOMBIE for w in workers) \
                and time.time() < deadline:
            time.sleep(0.1)
        assert not any(psutil.pid_exists(w) and psutil.Process(w).status() != psutil.STATUS_ZOMBIE for w in workers)


# --- Dask scheduler checks -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_fake_or_closed_scheduler_is_bad_input(tmp_path):
    pytest.importorskip("dask.distributed")
    path = write(tmp_path, SMALL)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        t = time.time()
        result = cli("grid", path, "--out", tmp_path / "o", "--executor", "dask", "--scheduler",
                     f"tcp://127.0.0.1:{server.server_address[1]}")
        assert result.returncode == 2 and time.time() - t < 30, result.stderr
        assert "not a Dask scheduler" in result.stderr and "Traceback" not in result.stderr
    finally:
        server.shutdown()
    with socket.socket() as s:  # a port with nothing listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = cli("grid", path, "--out", tmp_path / "o", "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert result.returncode == 2 and "cannot connect" in result.stderr
    result = cli("grid", path, "--out", tmp_path / "o", "--executor", "dask", "--scheduler", "tcp://127.0.0.1:notaport")
    assert result.returncode == 2 and "tcp://HOST:PORT" in result.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_ctrl_c_on_a_dask_run_is_quiet(tmp_path):
    pytest.importorskip("dask.distributed")
    path = write(tmp_path, LONG)
    out = tmp_path / "out"
    with process_group("grid", path, "--out", out, "--executor", "dask", "--workers", "2") as proc:
        wait_for_parts(out, 1)
        os.killpg(proc.pid, signal.SIGINT)  # reaches the client and the cluster's worker processes alike
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 130, err
        assert "Traceback" not in err and "run the same command again" in err
        assert_group_ends(proc.pid, 15)


@pytest.mark.parametrize("delay", [0.15, 0.4, 0.8])
def test_ctrl_c_while_starting_prints_no_traceback(tmp_path, delay):
    # Interpreter start-up, the imports, loading the kernel: an interrupt at any moment is one quiet line.
    path = write(tmp_path, LONG)
    with process_group("grid", path, "--out", tmp_path / "o", "--workers", "1") as proc:
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err


@pytest.mark.slow
def test_ctrl_c_before_anything_is_saved_ends_the_run_at_once_even_in_a_cold_compile(tmp_path):
    # Nothing to save yet (numba compiling the kernels from nothing, here in a cache folder of its own): one Ctrl-C
    # ends the run within a second, with one line, exit 130, and nothing in the results folder but what a later run
    # ignores or reuses.
    path = write(tmp_path, LONG)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    with process_group("grid", path, "--out", tmp_path / "o", "--workers", "1", env=env) as proc:
        deadline = time.time() + 60
        while not (tmp_path / "o").exists() and time.time() < deadline:  # the folder is locked: work has started
            time.sleep(0.05)
        time.sleep(1.0)  # inside the compile (it takes tens of seconds)
        sent = time.time()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        ended = time.time() - sent
    assert proc.returncode == 130, err
    assert ended < 1.0, ended
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "interrupted (SIGINT): no results were saved"
    assert not list((tmp_path / "o").glob("part-*.parquet"))


def test_a_first_signal_after_a_saved_part_waits_for_a_safe_point():
    # Once something is saved, the handler only records the signal; the run raises it at its next safe point.
    import signal as sig

    from hpsweep import exits

    old = {s: sig.getsignal(s) for s in (sig.SIGINT, sig.SIGTERM)}
    try:
        exits.interruptible()
        exits.check_interrupted()  # nothing waiting: returns
        exits.STOP.keeping = True
        sig.getsignal(sig.SIGTERM)(sig.SIGTERM, None)  # returns: recorded, not acted on
        with pytest.raises(exits.Interrupted) as e:
            exits.check_interrupted()
        assert e.value.signum == sig.SIGTERM
    finally:
        exits.STOP.signum, exits.STOP.keeping = None, False
        for s, h in old.items():
            sig.signal(s, h)


# --- parts written and read without pandas -------------------------------------------------------------------


def test_arrow_columns_round_trip_like_pyarrows_own_conversion():
    # The hand-built buffers must give what pyarrow's own numpy conversion gives (the reference), NaN as null
    # (Table.from_pandas semantics), on sliced and multi-chunk columns too.
    import numpy as np
    import pyarrow as pa

    from hpsweep.sweep.arrow import to_arrow, to_numpy

    rng = np.random.default_rng(7)
    floats = rng.normal(size=300)
    floats[[0, 5, 17, 299]] = np.nan
    ints = rng.integers(-2**40, 2**40, size=300)
    strings = np.array(rng.choice(["ok", "bottomed_out", "non_finite", "Ü-road", ""], size=300), dtype=object)
    for values in (floats, ints, strings):
        built = to_arrow(values)
        assert built.equals(pa.array(values, from_pandas=True)), values.dtype
        for column in (built, built.slice(3, 250), pa.chunked_array([built.slice(0, 7), built.slice(7)])):
            back = to_numpy(column)
            expected = np.asarray(column.to_numpy(zero_copy_only=False) if isinstance(column, pa.Array)
                                  else column.to_numpy())
            if values is floats:
                np.testing.assert_array_equal(back, expected)  # NaN where null, bit for bit elsewhere
            else:
                assert back.dtype == values.dtype and list(back) == list(expected)
    assert to_arrow(floats).null_count == 4


@pytest.mark.slow
def test_grid_imports_no_pandas_and_writes_what_pandas_reads(tmp_path):
    # `hpsweep grid` (fresh, 1 and 2 workers, and resumed with parts on disk) never imports pandas; on 1 worker not
    # multiprocessing (nothing forks); its parts are the rows that the pandas API returns, bit for bit.
    import numpy as np

    from hpsweep.stats import point_summaries, summarize

    path = write(tmp_path, SMALL)
    probe = ("import sys; from hpsweep._entry import main\n"
             "try: main(sys.argv[1:])\nexcept SystemExit as e: assert not e.code, e.code\n"
             "print('pandas' in sys.modules, 'multiprocessing' in sys.modules)")
    for k, args in enumerate((["--workers", "1"], ["--workers", "2", "--force"])):
        run = subprocess.run([sys.executable, "-c", probe, "grid", str(path), "--out", str(tmp_path / "o"), *args],
                             capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        pandas_imported, forked = run.stdout.strip().splitlines()[-1].split()
        assert pandas_imported == "False"
        assert forked == ("False" if k == 0 else "True")
    part = sorted((tmp_path / "o").glob("part-*.parquet"))[0]
    part.unlink()  # resumed: one part is recomputed, the other read back from disk
    run = subprocess.run([sys.executable, "-c", probe, "grid", str(path), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and run.stdout.strip().splitlines()[-1].split()[0] == "False", run.stderr
    api = run_sweep(load_sweep(path), tmp_path / "api", workers=1)
    disk = pd.read_parquet(tmp_path / "o").sort_values(["point", "seed"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(disk, api, check_exact=True)
    # The grid's numpy summary is the pandas one (the same GroupSummary per point).
    from hpsweep.sweep import compute_sweep

    rows = compute_sweep(load_sweep(path), tmp_path / "o")
    for mine, theirs in zip(point_summaries(rows, ["charge_pressure"]),
                            summarize(api, ["point", "charge_pressure"]).to_dict("records"), strict=True):
        assert mine.keys() == theirs.keys()
        assert mine.pop("ci_warning") == theirs.pop("ci_warning")  # the one text column
        np.testing.assert_array_equal(np.array(list(mine.values()), dtype=float),
                                      np.array(list(theirs.values()), dtype=float))
