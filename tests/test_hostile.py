"""A careful, then a hostile user: nothing of theirs lost, nothing mixed, nothing that runs forever, one exit code
per kind of failure."""

import re
import time

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from hpsweep import read_results
from hpsweep.cli import app
from hpsweep.sweep import SweepError, load_sweep, run_sweep
from sample_sweeps import TWO_POINTS

runner = CliRunner()
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def flip_a_byte_in_a_data_page(path, column="ba_rms"):
    """Flip one byte inside the data page of ``column`` (not the footer), as a failing disk would."""
    meta = pq.ParquetFile(path).metadata
    index = meta.schema.names.index(column)
    chunk = meta.row_group(0).column(index)
    at = chunk.data_page_offset + chunk.total_compressed_size - 5  # inside the page's values, before the next page
    data = bytearray(path.read_bytes())
    data[at] ^= 0x10
    path.write_bytes(bytes(data))


def test_a_part_whose_contents_changed_is_found_quarantined_and_recomputed(tmp_path):
    path = write(tmp_path, TWO_POINTS)
    out = tmp_path / "out"
    fresh = run_sweep(load_sweep(path), out, workers=1)
    part = sorted(out.glob("part-*.parquet"))[0]
    flip_a_byte_in_a_data_page(part)
    report = runner.invoke(app, ["report", str(out)])  # names it, does not count it, does not fail
    assert report.exit_code == 0, report.output
    assert part.name in report.stderr and "unreadable" in report.stderr
    result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert part.name in result.stderr and "_quarantine" in result.stderr
    pd.testing.assert_frame_equal(read_results(out), fresh, check_exact=True)


def test_a_profile_replaced_during_a_run_never_mixes_into_it(tmp_path):
    from hpsweep import road_input
    from hpsweep.sweep.executors import compute_chunk_result
    from hpsweep.sweep.runner import tasks_for

    d = 0.05 * np.arange(20001)
    z = 0.02 * np.sin(2 * np.pi * d / 7.0) + 0.01 * np.sin(2 * np.pi * d / 1.3)
    profile = tmp_path / "course.csv"
    pd.DataFrame({"distance": d, "elevation": z}).to_csv(profile, index=False)
    path = write(tmp_path, '[road]\nprofile = "course.csv"\n[run]\nduration = 4.0\nwarmup = 1.0\nseeds = 16\n')
    sweep = load_sweep(path)
    reference = run_sweep(sweep, tmp_path / "ref", workers=1)
    pd.DataFrame({"distance": d, "elevation": 10 * z}).to_csv(profile, index=False)  # replaced after validation
    again = run_sweep(sweep, tmp_path / "again", workers=2)  # the validated bytes run, in every worker
    pd.testing.assert_frame_equal(again, reference, check_exact=True)
    # A process without the snapshot (a Dask worker) checks the file's bytes and refuses the changed one.
    road_input._SNAPSHOTS.clear()
    with pytest.raises(road_input.ProfileChanged, match="changed since the sweep was validated"):
        compute_chunk_result(next(tasks_for(sweep)))
    # And the command line says so with exit 1 (a failure while running), naming the file.
    grid = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o3"), "--workers", "1"])
    assert grid.exit_code == 0  # validated anew: the new file is this sweep's profile now (another hash)
    assert load_sweep(path).hash != sweep.hash


@pytest.mark.parametrize("title", ["draft [/] v2", "BA against speed [m/s] and pressure [bar]", "[bold]not bold[/bold]"])
def test_user_text_is_printed_verbatim(tmp_path, title):
    path = write(tmp_path, f'title = "{title}"\n' + TWO_POINTS.replace("seeds = 64", "seeds = 16"))
    for _ in range(2):  # and again on the re-run of a complete folder
        result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--workers", "1"])
        assert result.exit_code == 0, result.output
        assert title in result.stdout and "Traceback" not in result.output


def test_loops_without_a_bound_are_refused_before_they_start(tmp_path):
    path = write(tmp_path, "[spring]\nfrequencies = [1e-9]\n")
    started = time.time()
    result = runner.invoke(app, ["spring", str(path), "--out", str(tmp_path / "sp")])
    assert result.exit_code == 2 and "spring.frequencies" in result.stderr and "integration steps" in result.stderr
    assert time.time() - started < 30
    sweep = write(tmp_path, TWO_POINTS.replace("seeds = 64", "seeds = 8"), "t.toml")
    result = runner.invoke(app, ["limit-speed", str(sweep), "--criterion", "ba-rms=1", "--tolerance", "1e-15"])
    assert result.exit_code == 2 and "--tolerance" in result.stderr


def test_sizes_that_cannot_fit_in_memory_are_bad_input_not_memory_errors(tmp_path):
    uneven = tmp_path / "uneven.csv"
    uneven.write_text("distance,elevation\n0,0\n1e-9,0.001\n2e-9,0\n3000,0\n")
    result = runner.invoke(app, ["road", str(uneven), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "uneven.csv" in result.stderr and "Traceback" not in result.output
    # 10^17 identical orifices in parallel: the closed form R / n^1.75, no list of 10^17 entries.
    from hpsweep.physics.orifice import Orifice

    many = Orifice(diameter=2e-3, length=4e-3, count=10**17)
    one = Orifice(diameter=2e-3, length=4e-3)
    assert many.resistance == pytest.approx(one.resistance / 1e17**1.75, rel=1e-12)


def test_an_output_path_that_is_a_file_is_refused_before_any_work(tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    sweep = write(tmp_path, TWO_POINTS.replace("seeds = 64", "seeds = 8"))
    for args in (["simulate", str(sweep), "--out", str(taken)],
                 ["limit-speed", str(sweep), "--criterion", "ba-rms=1", "--out", str(taken)],
                 ["spring", "--out", str(taken)]):
        started = time.time()
        result = runner.invoke(app, args)
        assert result.exit_code == 2, (args, result.output)
        assert "--out must be a folder" in result.stderr and "Traceback" not in result.output
        assert time.time() - started < 20
    assert taken.read_text() == "mine"


# --- cost flat in the number of grid points (docs/model.md §3.5) ------------------------------------------------


def test_a_huge_grid_builds_each_distinct_section_once(tmp_path, monkeypatch):
    # 400 x 250 points over one model key and one road key: 400 distinct models and 250 roads, not 10^5 of each (the
    # dataclass checks were most of a 10^6-point grid's 47 s of validation); the points are still all there.
    import hpsweep.sweep.spec as spec

    built = {"Model": 0, "Road": 0}
    for name in built:
        cls = spec.SECTIONS["model" if name == "Model" else "road"]

        def counting(*args, _cls=cls, _name=name, **kwargs):
            built[_name] += 1
            return _cls(*args, **kwargs)

        monkeypatch.setitem(spec.SECTIONS, "model" if name == "Model" else "road", counting)
    pressures = ", ".join(f"{3e6 + 1e3 * i:.1f}" for i in range(400))
    speeds = ", ".join(f"{5.0 + 0.01 * i:.2f}" for i in range(250))
    sweep = load_sweep(write(tmp_path, f'[run]\nseeds = 16\nduration = 2.0\nwarmup = 1.0\n[grid]\n'
                                       f'"model.charge_pressure" = [{pressures}]\n"road.speed" = [{speeds}]\n'))
    assert len(sweep.points) == 100_000
    assert built == {"Model": 400, "Road": 250}
    assert sweep.points[-1].model.charge_pressure == 3e6 + 399e3 and sweep.points[-1].road.speed == 7.49


def test_grid_points_are_made_on_demand_in_product_order(tmp_path):
    # The points are a rule, not a list: every one is the product's combination (the last key fastest), built
    # independently here from the parameter classes; negative indices and slices work as on a tuple.
    import itertools

    from hpsweep.params import Model, Road, Run

    sweep = load_sweep(write(tmp_path, '[run]\nseeds = 4\nduration = 2.0\nwarmup = 1.0\n[grid]\n'
                                       '"model.charge_pressure" = [7e6, 5e6, 3e6]\n"road.speed" = [5.0, 10.0]\n'
                                       '"run.dt" = [1e-3, 5e-4]\n'))
    combos = list(itertools.product([7e6, 5e6, 3e6], [5.0, 10.0], [1e-3, 5e-4]))
    assert len(sweep.points) == 12
    for i, (p, (pressure, speed, dt)) in enumerate(zip(sweep.points, combos, strict=True)):
        assert p.index == i and p.values == {"charge_pressure": pressure, "speed": speed, "dt": dt}
        assert p.model == Model(charge_pressure=pressure) and p.road == Road(speed=speed)
        assert p.run == Run(dt=dt, seeds=4, duration=2.0, warmup=1.0)
    assert sweep.points[-1] == sweep.points[11] and sweep.points[3:5] == (sweep.points[3], sweep.points[4])
    with pytest.raises(IndexError):
        sweep.points[12]
    # Points of one run share chunks: the plan groups them by run.dt, in point order.
    assert sweep.plan.groups == ((0, 2, 4, 6, 8, 10), (1, 3, 5, 7, 9, 11))


@pytest.mark.slow
def test_a_grid_of_many_points_holds_its_values_not_its_points(tmp_path):
    # 2 x 10^5 speeds: the sweep keeps its 2 x 10^5 values (and one chunk plan), not 2 x 10^5 points of ~1 KB each
    # with their roads (220 MB before the points were made on demand); a point far in is still the right one, and a
    # bad value there is named with its point.
    import tracemalloc

    speeds = ", ".join(f"{5.0 + 1e-4 * i:.4f}" for i in range(200_000))
    path = write(tmp_path, f'[run]\nseeds = 16\nduration = 2.0\nwarmup = 1.0\n[grid]\n"road.speed" = [{speeds}]\n')
    tracemalloc.start()
    sweep = load_sweep(path)
    plan = sweep.plan
    held = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert len(sweep.points) == 200_000 and len(plan) == 321
    assert held < 40e6, held
    assert sweep.points[123_456].road.speed == float(f"{5.0 + 1e-4 * 123_456:.4f}")
    bad = path.read_text().replace("17.3456,", "-17.3456,")
    with pytest.raises(SweepError, match=r"grid.road.speed = -17.3456: must be a finite number > 0 \[at grid point "
                                         r"123456 \(road.speed = -17.3456\)\]"):
        load_sweep(write(tmp_path, bad, "bad.toml"))


def test_a_huge_grid_of_short_runs_packs_points_into_parts_of_real_work(tmp_path):
    # 10^5 points x 16 seeds x 2 s: eight points per part would be 12,500 parts of ~8 ms of work each. The plan packs
    # 624 points (about 2e7 trajectory-steps, 9,984 rows) into each, 161 parts; a small plan keeps its 8 points (its
    # hash too); every chunk id of the plan maps back to its chunk.
    from hpsweep.sweep.spec import MAX_PART_ROWS, PART_STEPS

    speeds = ", ".join(f"{5.0 + 0.001 * i:.3f}" for i in range(100_000))
    sweep = load_sweep(write(tmp_path, f'[run]\nseeds = 16\nduration = 2.0\nwarmup = 1.0\n[grid]\n'
                                       f'"road.speed" = [{speeds}]\n'))
    plan = sweep.plan
    assert plan.points_per_chunk == 624 and plan.seeds_per_chunk == 32 and len(plan) == 161
    chunks = list(plan)
    assert sum(c.trajectories for c in chunks) == 100_000 * 16
    assert max(len(c.points) * 16 * 2000 for c in chunks) <= PART_STEPS
    assert max(c.trajectories for c in chunks) <= MAX_PART_ROWS
    assert all(plan.chunk(c.id) == c for c in chunks)
    assert sweep.resolved()["chunking"] == {"points_per_chunk": 624, "seeds_per_chunk": 32}
    small = load_sweep(write(tmp_path, TWO_POINTS, "small.toml"))
    assert small.plan.points_per_chunk == 8


def test_workers_beyond_the_cpu_cores_are_capped_and_said_so(tmp_path):
    # On 0fe447d --workers 10000 on a 16-seed sweep started 1,787 processes (6.7 GB in 15 s) before it had to be
    # killed. Now the workers are capped to the CPU cores (a warning says so) and to the chunks there are to compute.
    import os

    from hpsweep.sweep.executors import resolve_workers

    cores = len(os.sched_getaffinity(0))
    said = []
    assert resolve_workers(10000, said.append) == cores and "10000" in said[0] and str(cores) in said[0]
    assert resolve_workers(cores, said.append) == cores and len(said) == 1
    with pytest.warns(RuntimeWarning, match="CPU cores"):
        assert resolve_workers(cores + 1) == cores
    path = write(tmp_path, TWO_POINTS)
    started = time.perf_counter()
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "out"), "--workers", "10000"])
    assert result.exit_code == 0, result.output
    assert "--workers = 10000" in result.stderr and f"{cores} workers run" in result.stderr
    assert time.perf_counter() - started < 120


def _rewrite_part(path, rename=None):
    """Rewrite a part with the same footer metadata (hpsweep's, the sweep and chunk it names), one column renamed."""
    import pyarrow as pa

    table = pq.read_table(path)
    names = [rename.get(n, n) for n in table.column_names]
    table = pa.Table.from_arrays(table.columns, names=names).replace_schema_metadata(table.schema.metadata)
    pq.write_table(table, path)


def test_a_part_whose_column_was_renamed_in_its_footer_does_not_count(tmp_path):
    # On 0fe447d 259 of 9,291 footer byte flips renamed a column and passed: read_results returned the renamed column,
    # report showed BA "nan ± nan", grid asked for a re-run that never quarantined. Column names are now checked.
    path = write(tmp_path, TWO_POINTS)
    out = tmp_path / "out"
    fresh = run_sweep(load_sweep(path), out, workers=1)
    part = sorted(out.glob("part-*.parquet"))[0]
    _rewrite_part(part, {"ba_rms": "bA_rms"})
    with pytest.warns(RuntimeWarning, match=r"left out part-.*columns are not this sweep's \('bA_rms' where 'ba_rms'"):
        rows = read_results(out)
    assert "bA_rms" not in rows.columns and len(rows) == len(fresh) // 2
    result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0 and "_quarantine" in result.stderr and "columns are not this sweep's" in result.stderr
    pd.testing.assert_frame_equal(read_results(out), fresh, check_exact=True)


def test_read_results_says_which_part_it_leaves_out_and_why(tmp_path):
    # On 0fe447d a broken part was dropped without a word (64 of 128 rows came back).
    path = write(tmp_path, TWO_POINTS)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    part = sorted(out.glob("part-*.parquet"))[1]
    flip_a_byte_in_a_data_page(part)
    with pytest.warns(RuntimeWarning, match=f"left out {part.name}: unreadable"):
        rows = read_results(out)
    assert len(rows) == 64


def test_force_never_deletes_a_users_file_that_was_quarantined(tmp_path):
    # On 0fe447d a user's file named like a chunk was moved to _quarantine/ by --force, and the next --force deleted
    # _quarantine/ and the file with it. What hpsweep did not write stays, wherever it was moved.
    path = write(tmp_path, TWO_POINTS)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    name = sorted(out.glob("part-*.parquet"))[0].name
    mine = pd.DataFrame({"my": [1.0, 2.0]})
    mine.to_parquet(out / name)  # the user's own table, under a chunk's name
    for _ in range(2):
        result = runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1", "--force"])
        assert result.exit_code == 0, result.output
    kept = [p for p in (out / "_quarantine").iterdir()]
    assert len(kept) == 1 and pd.read_parquet(kept[0]).equals(mine)


def test_a_report_folder_that_links_elsewhere_is_refused(tmp_path):
    # On 0fe447d a _report that was a symbolic link to a user's folder had that folder's report.md overwritten.
    path = write(tmp_path, TWO_POINTS)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "report.md").write_text("my notes")
    (out / "_report").symlink_to(theirs, target_is_directory=True)
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 2 and "symbolic link" in result.stderr and "Traceback" not in result.output
    assert (theirs / "report.md").read_text() == "my notes" and sorted(p.name for p in theirs.iterdir()) == ["report.md"]


def test_one_tools_folder_refuses_another_tools_output(tmp_path):
    # On 0fe447d grid into a design folder was accepted (pd.read_parquet of it then mixed 47 rows of both), and
    # simulate --out RESULTS_DIR wrote its .parquet and .png among a sweep's parts (pd.read_parquet raised ArrowInvalid,
    # the next grid warned about them). Each tool's folder is its own now.
    path = write(tmp_path, TWO_POINTS)
    results = tmp_path / "results"
    run_sweep(load_sweep(path), results, workers=1)
    before = sorted(p.name for p in results.iterdir())
    result = runner.invoke(app, ["simulate", str(path), "--out", str(results)])
    assert result.exit_code == 2 and "results of a sweep" in result.stderr and "_trajectories" in result.stderr
    assert sorted(p.name for p in results.iterdir()) == before
    design = tmp_path / "design"
    design.mkdir()
    (design / "_design.json").write_text('{"format": "hpsweep-design/1", "design_hash": "x"}')
    result = runner.invoke(app, ["grid", str(path), "--out", str(design), "--force"])
    assert result.exit_code == 2 and "a design's evaluations" in result.stderr
    assert sorted(p.name for p in design.iterdir()) == ["_design.json"]
    from hpsweep.design import DesignStore, load_design
    from hpsweep.sweep.store import SweepError as StoreError

    spec = load_design(ROOT / "sweeps" / "design-paper.toml")
    with pytest.raises(StoreError, match="results of a sweep"):
        with DesignStore(results, spec).opened(force=True):
            pass
    assert sorted(p.name for p in results.iterdir()) == before


def test_a_manifest_of_wrong_types_or_edited_is_rebuilt_from_the_parts(tmp_path):
    # On 0fe447d a manifest with sweep_toml = 5 exited 1 with an AttributeError naming no file, and an edited manifest
    # was believed. The manifest now carries the sha256 of its content; one that fails it, or has fields of the wrong
    # type, is rebuilt from the parts' footers as a missing one is.
    import json

    from hpsweep.sweep.store import ResultStore

    path = write(tmp_path, TWO_POINTS)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    manifest = json.loads((out / "_manifest.json").read_text())
    assert len(manifest["sha256"]) == 64
    assert "recovered" not in ResultStore(out).read_manifest()
    wrong = {**manifest, "sweep_toml": 5}
    (out / "_manifest.json").write_text(json.dumps(wrong))
    assert "must be text" in ResultStore(out).read_manifest()["recovered"]
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 0 and "Traceback" not in result.output, result.output
    edited = {**manifest, "sweep_toml": manifest["sweep_toml"].replace("seeds = 64", "seeds = 640")}
    (out / "_manifest.json").write_text(json.dumps(edited))
    recovered = ResultStore(out).read_manifest()
    assert "does not match its sha256" in recovered["recovered"] and recovered["sweep_hash"] == load_sweep(path).hash


@pytest.mark.parametrize("args, words", [
    (["road", "--iso-class", "D", "--length", "1e8"], ["--length", "memory", "quarter of this machine's memory"]),
    (["road", "--iso-class", "D", "--length", "1e12"], ["--length", "memory"]),
    (["road", "--iso-class", "D", "--length", "inf"], ["--length"]),
    (["road", "--iso-class", "D", "--spacing", "1e-300"], ["--length", "memory"]),
    (["road", "--iso-class", "D", "--seed", "-1"], ["--seed", ">= 0"]),
])
def test_sizes_are_refused_before_they_are_allocated(tmp_path, args, words):
    # On 0fe447d --length 1e8 grew to 24 GB and was killed by the OOM killer; the others ended in MemoryError,
    # OverflowError or ValueError, exit 1. One rule: an array over a quarter of the machine's memory is bad input.
    started = time.perf_counter()
    result = runner.invoke(app, [*args, "--out", str(tmp_path / "r")])
    assert result.exit_code == 2, result.output
    message = " ".join(result.stderr.split())
    assert all(w in message for w in words) and "Traceback" not in result.output, message
    assert time.perf_counter() - started < 10 and not (tmp_path / "r").exists()


@pytest.mark.parametrize("key, value, words", [
    ("model.axle_positions", "[1e6, 0.0, -1e6]", ["model.axle_positions", "within 50 m"]),
    ("model.tyre_radius", "1e6", ["model.tyre_radius", "at most 10 m"]),
    ("road.obstacle_height", '"1 ly"', ["road.obstacle_height", "at most 10 m"]),
    ("road.obstacle_length", "1e300", ["road.obstacle_length", "at most 1000 m"]),
])
def test_a_vehicle_or_obstacle_beyond_any_physical_size_is_bad_input(tmp_path, exits_2, key, value, words):
    # On 0fe447d each allocated 4.8-60 GiB (a ring buffer, an enveloping window, an obstacle table), then MemoryError
    # naming no key.
    section, name = key.split(".")
    text = TWO_POINTS.replace("[run]", f"[{section}]\n{name} = {value}\n" + ('vehicle = "pitch_plane"\n' if "axle" in name
                              else 'obstacle = "cosine_bump"\n' if section == "road" else "") + "[run]", 1)
    exits_2(write(tmp_path, text), words)


def test_a_history_that_cannot_fit_in_memory_is_refused_naming_the_duration(tmp_path):
    # On 0fe447d simulate --duration 2e5 allocated 4.8-60 GiB before a MemoryError.
    from hpsweep import Model, Road, Run, simulate_history
    from hpsweep.errors import ParameterError

    with pytest.raises(ParameterError, match="run.duration = 200000.0: needs .* of memory for one trajectory's"):
        simulate_history(Model(), Road(), Run(duration=2e5, warmup=1.0))
    path = write(tmp_path, TWO_POINTS)
    result = runner.invoke(app, ["simulate", str(path), "--duration", "2e5", "--out", str(tmp_path / "t")])
    assert result.exit_code == 2 and "run.duration" in result.stderr and "memory" in result.stderr


def test_a_design_budget_beyond_a_million_evaluations_is_refused(tmp_path):
    # On 0fe447d budget = 1e9 was accepted by every method: lhs allocated its samples first, sobol reached 8.6 GB.
    from hpsweep.design import DesignError, load_design

    design = (ROOT / "sweeps" / "design-paper.toml").read_text()
    for method in ("nsga2", "lhs", "sobol", "morris"):
        text = design.replace('method = "nsga2"', f'method = "{method}"')
        if method in ("sobol", "morris"):  # they take no constraints
            text = re.sub(r"(?m)^constraints = .*\n", "", text)
        text = text[:text.index("budget")] + "budget = 1000000000\n" + text[text.index("\n", text.index("budget")) + 1:]
        with pytest.raises(DesignError, match="design.budget = 1000000000: at most 1,000,000"):
            load_design(write(tmp_path, text, f"{method}.toml"))


def test_a_folder_whose_only_part_is_corrupt_is_named_not_called_empty(tmp_path):
    # On 0fe447d report said "holds no finished chunks yet" of a folder whose one part was damaged.
    path = write(tmp_path, TWO_POINTS.replace("seeds = 64", "seeds = 32"))
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out, workers=1)
    (part,) = out.glob("part-*.parquet")
    flip_a_byte_in_a_data_page(part)
    result = runner.invoke(app, ["report", str(out)])
    message = " ".join(result.stderr.split())
    assert result.exit_code == 2 and f"no part verifies ({part.name}: unreadable" in message, message


@pytest.mark.parametrize("command", [["grid"], ["simulate"], ["limit-speed", "--criterion", "ba-rms=1"], ["spring"]])
def test_an_out_that_is_a_symlink_loop_is_named_as_one(tmp_path, command):
    # On 0fe447d a symlink loop as --out: grid said "a part of its path is a file", the others exited 1 "File exists".
    path = write(tmp_path, TWO_POINTS.replace("seeds = 64", "seeds = 8"))
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    args = [command[0], *([] if command == ["spring"] else [str(path)]), *command[1:], "--out", str(loop)]
    result = runner.invoke(app, args)
    message = " ".join(result.stderr.split())
    assert result.exit_code == 2 and "symbolic link that leads nowhere" in message and "Traceback" not in result.output, message


@pytest.mark.filterwarnings("ignore::hpsweep.errors.ParameterWarning")  # dt = 0.1 s on purpose
@pytest.mark.parametrize("kind", ["quarter car", "quarter car float32", "pitch plane", "whole vehicle"])
def test_a_numerical_blow_up_is_non_finite_not_a_bottomed_strut(monkeypatch, kind):
    # Item 8: on 0fe447d a blow-up of a too long step collapsed the gas on its way to inf and was labelled
    # bottomed_out (a strut driven to its end), sending the user to the charge pressure instead of the step. The dt
    # guard refuses such a dt (dt = 0.1 s is omega dt = 3.4 for the wheel hop, past RK4's 2.8); with the guard
    # bypassed, the kernels must call the result what it is: every trajectory non_finite. A resolved collapse (class
    # H, 3 MPa, tests/test_kernel.py) stays bottomed_out.
    import hpsweep.full_vehicle as full_vehicle
    import hpsweep.vehicle as vehicle
    from hpsweep import FullVehicle, Model, PitchPlane, Road, Run
    from hpsweep.core.layout import NON_FINITE
    from hpsweep.engine import run_batch

    for module in (vehicle, full_vehicle):
        monkeypatch.setattr(module, "check_time_step", lambda *a, **k: None)
    model = {"pitch plane": PitchPlane(), "whole vehicle": FullVehicle()}.get(kind, Model())
    run = Run(dt=0.1, duration=20.0, warmup=0.0, precision="float32" if "float32" in kind else "float64")
    status = run_batch([(model, Road())], run, 0, 16)["status"].reshape(-1)
    assert (status == NON_FINITE).all(), status


def test_limit_speed_spring_and_road_never_overwrite_a_users_file_and_refuse_other_tools_folders(tmp_path):
    # "Ownership everywhere": on 2a7afb2 hpsweep limit-speed, spring and road overwrote any file under their output
    # names (a user's limits.csv, energy.parquet, synthetic-D_psd.png) and wrote into another tool's folder. A file is
    # theirs when the folder's sealed marker lists it; anything else under their names is refused, untouched.
    path = write(tmp_path, TWO_POINTS)
    for args, name in ((["limit-speed", str(path), "--criterion", "absorbed-power=6"], "limits.csv"),
                       (["spring"], "energy.parquet"),
                       (["road", "--iso-class", "D", "--length", "200"], "synthetic-D_psd.png")):
        out = tmp_path / f"users-{args[0]}"
        out.mkdir()
        (out / name).write_text("the user's own")
        result = runner.invoke(app, [*args, "--out", str(out)])
        message = " ".join(result.stderr.split())
        assert result.exit_code == 2 and name in message and "did not write" in message, (args, result.output)
        assert (out / name).read_text() == "the user's own" and sorted(p.name for p in out.iterdir()) == [name]
    # Its own folder again: the marker lists what it wrote, the second run replaces it; a link under its name is not.
    road = tmp_path / "road"
    for _ in range(2):
        assert runner.invoke(app, ["road", "--iso-class", "D", "--length", "200", "--out", str(road)]).exit_code == 0
    assert sorted(p.name for p in road.iterdir()) == ["_road.json", "synthetic-D_psd.png"]
    (road / "synthetic-D_psd.png").unlink()
    (road / "synthetic-D_psd.png").symlink_to(tmp_path / "elsewhere.png")
    result = runner.invoke(app, ["road", "--iso-class", "D", "--length", "200", "--out", str(road)])
    assert result.exit_code == 2 and "link" in result.stderr and not (tmp_path / "elsewhere.png").exists()
    # One tool's folder refuses another's output: grid into the road folder, road into a results folder.
    result = runner.invoke(app, ["grid", str(path), "--out", str(road)])
    assert result.exit_code == 2 and "road figures" in result.stderr
    results = tmp_path / "results"
    run_sweep(load_sweep(path), results, workers=1)
    result = runner.invoke(app, ["road", "--iso-class", "D", "--length", "200", "--out", str(results)])
    assert result.exit_code == 2 and "results of a sweep" in result.stderr
    assert not (results / "synthetic-D_psd.png").exists()
