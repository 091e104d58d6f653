"""The design loop (docs/model.md §8) against the exact linear quarter car, its determinism, common random numbers,
and every bad design file."""

import itertools
import math

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

pytest.importorskip("pymoo")
pytest.importorskip("SALib")

from hpsweep.cli import app  # noqa: E402
from hpsweep.design import Evaluator, load_design, non_dominated, run_design  # noqa: E402
from hpsweep.params import Model, Road  # noqa: E402
from hpsweep.physics.linear import stationary_rms  # noqa: E402

runner = CliRunner()

LINEAR = """name = "lin"
[model]
spring = "linear"
[road]
iso_class = "D"
[run]
duration = {duration}
warmup = 2.0
seeds = {seeds}
[design]
method = "{method}"
objectives = {objectives}
budget = {budget}
population = {population}
seed = 3
confirm_seeds = {confirm}
[design.space]
"model.linear_stiffness" = {{low = "40 kN/m", high = "400 kN/m", log = true}}
"model.linear_damping" = {{low = 2000.0, high = 30000.0, log = true}}
"""


def linear(tmp_path, name="lin.toml", method="nsga2", objectives='["ba_rms", "dtd_rms"]', budget=48, population=16,
           seeds=32, confirm=256, duration=12.0, extra=""):
    path = tmp_path / name
    path.write_text(LINEAR.format(method=method, objectives=objectives, budget=budget, population=population,
                                  seeds=seeds, confirm=confirm, duration=duration) + extra)
    return path


def exact(k, c):
    m, r = Model(), Road()
    return stationary_rms(m.sprung_mass, m.unsprung_mass, m.tyre_stiffness, k, c, r.G0, r.speed, r.f0)


@pytest.mark.slow
def test_an_nsga2_front_of_the_linear_quarter_car_lies_on_its_exact_front(tmp_path):
    result = run_design(load_design(linear(tmp_path)), tmp_path / "out", workers=2)
    front = result.front
    assert len(front) >= 5
    # Every confirmed point (256 fresh seeds x 10 s: its 95 % CI is ~1.2 % of BA and DTD) within 4 % of the exact
    # stationary RMS (a Lyapunov solve) at its own parameters: ~6 CI half-widths, so a wrong estimator or a biased
    # confirmation fails, Monte Carlo noise does not.
    for _, r in front.iterrows():
        truth = exact(r.linear_stiffness, r.linear_damping)
        assert r.ba_rms == pytest.approx(truth["ba_rms"], rel=0.04)
        assert r.dtd_rms == pytest.approx(truth["dtd_rms"], rel=0.04)
        assert r.ba_rms_ci < 0.02 * r.ba_rms
    # Its hypervolume (exact values at the front's parameters) against the exact front's over the same box, from a
    # 60 x 60 log grid, both with the reference point at the grid's worst BA and DTD: 48 evaluations of NSGA-II cover
    # most of it.
    ks, cs = np.geomspace(40e3, 400e3, 60), np.geomspace(2000.0, 30000.0, 60)
    grid = np.array([[exact(k, c)["ba_rms"], exact(k, c)["dtd_rms"]] for k, c in itertools.product(ks, cs)])
    from pymoo.indicators.hv import HV

    hv = HV(ref_point=grid.max(axis=0))
    found = np.array([[exact(r.linear_stiffness, r.linear_damping)["ba_rms"],
                       exact(r.linear_stiffness, r.linear_damping)["dtd_rms"]] for _, r in front.iterrows()])
    assert hv(found) > 0.9 * hv(grid[non_dominated(grid)])


def _quadrature_indices(f, n=10):
    """First-order and total Sobol indices of ``f(u1, u2, u3)`` over the unit cube by Gauss-Legendre quadrature
    (``n`` nodes per axis): S1_i = Var(E[Y | u_i]) / Var Y, ST_i = E[Var(Y | u_~i)] / Var Y."""
    x, w = np.polynomial.legendre.leggauss(n)
    u, w = 0.5 * (x + 1.0), 0.5 * w
    y = np.array([[[f(a, b, c) for c in u] for b in u] for a in u])
    mean = np.einsum("i,j,k,ijk", w, w, w, y)
    var = np.einsum("i,j,k,ijk", w, w, w, (y - mean) ** 2)
    s1, st = [], []
    for axis in range(3):
        z = np.moveaxis(y, axis, 0)  # this parameter first
        conditional = np.einsum("j,k,ijk->i", w, w, z)
        s1.append(float(np.einsum("i,i", w, (conditional - mean) ** 2) / var))
        inner_mean = np.einsum("i,ijk->jk", w, z)
        inner_var = np.einsum("i,ijk->jk", w, (z - inner_mean[None]) ** 2)
        st.append(float(np.einsum("j,k,jk", w, w, inner_var) / var))
    return np.array(s1), np.array(st)


@pytest.mark.slow
def test_sobol_indices_agree_with_the_exact_rms_by_quadrature(tmp_path):
    # Three parameters of the linear quarter car; the exact BA by a Lyapunov solve at each quadrature node gives the
    # indices without Monte Carlo; the design's indices come from the simulated, pooled BA (64 seeds per candidate,
    # whose own noise adds about 1 % of the variance), with SALib's bootstrap CIs.
    extra = '"model.unsprung_mass" = [400.0, 900.0]\n'
    path = linear(tmp_path, method="sobol", objectives="[]", budget=640, population=16, seeds=64, duration=12.0,
                  extra=extra)
    result = run_design(load_design(path), tmp_path / "out", workers=2)
    assert not result.indices.metric.str.startswith("twin_").any()  # the twin's columns are controls, not ride metrics
    ix = result.indices[result.indices.metric == "ba_rms"].set_index("parameter")

    def f(u1, u2, u3):
        k = math.exp(math.log(40e3) + u1 * math.log(10.0))
        c = math.exp(math.log(2000.0) + u2 * math.log(15.0))
        m = Model()
        mu = 400.0 + 500.0 * u3
        return stationary_rms(m.sprung_mass, mu, m.tyre_stiffness, k, c, Road().G0, Road().speed, Road().f0)["ba_rms"]

    s1, st = _quadrature_indices(f)
    keys = ["model.linear_stiffness", "model.linear_damping", "model.unsprung_mass"]
    for i, key in enumerate(keys):
        # within the bootstrap CI plus 0.05 (N = 128 Saltelli samples: the estimators' own spread)
        assert abs(ix.loc[key, "S1"] - s1[i]) < ix.loc[key, "S1_conf"] + 0.05, (key, ix.loc[key, "S1"], s1[i])
        assert abs(ix.loc[key, "ST"] - st[i]) < ix.loc[key, "ST_conf"] + 0.05, (key, ix.loc[key, "ST"], st[i])
    assert st[0] > st[2] and ix.loc[keys[0], "ST"] > ix.loc[keys[2], "ST"]  # the stiffness matters most for BA


def test_the_same_design_gives_the_same_front_with_1_or_2_workers_and_after_an_interruption(tmp_path):
    path = linear(tmp_path, budget=24, population=8, seeds=16, confirm=32, duration=4.0)
    design = load_design(path)
    one = run_design(design, tmp_path / "one", workers=1)
    two = run_design(design, tmp_path / "two", workers=2)
    pd.testing.assert_frame_equal(one.evaluations, two.evaluations, check_exact=True)
    pd.testing.assert_frame_equal(one.front, two.front, check_exact=True)
    # An interrupted run: the last generation and the confirmation were never written. The same command again
    # recomputes only those and gives the same result, bit for bit.
    batches = sorted((tmp_path / "two" / "_batches").glob("batch-*.json"))
    for stale in batches[-2:]:
        stale.unlink()
    (tmp_path / "two" / "front.parquet").unlink()
    again = run_design(design, tmp_path / "two", workers=2)
    pd.testing.assert_frame_equal(again.front, one.front, check_exact=True)
    pd.testing.assert_frame_equal(again.evaluations, one.evaluations, check_exact=True)


def test_common_random_numbers_pair_the_candidates(tmp_path):
    design = load_design(linear(tmp_path, seeds=64, duration=12.0))
    evaluate = Evaluator(design, workers=2)
    u = np.array([[0.5, 0.5], [0.5, 0.5], [0.52, 0.5]])
    same, twin, close = evaluate(u, seed=7, seeds=64)
    assert same == twin  # identical parameters, identical seeds: identical metrics
    # Close candidates on common seeds differ by far less than the same pair on independent seeds: the differences
    # the optimiser compares are not noise. Replicates: 8 master seeds. The plain estimates show the pairing; the
    # control-variate ones (docs/model.md §1.6; for this linear car the twin is the car) have almost no noise left.
    paired, independent, controlled = [], [], []
    for s in range(8):
        a, b = evaluate(u[[0, 2]], seed=100 + s, seeds=64)
        (c,) = evaluate(u[[2]], seed=200 + s, seeds=64)
        paired.append(b["ba_rms_plain"] - a["ba_rms_plain"])
        independent.append(c["ba_rms_plain"] - a["ba_rms_plain"])
        controlled.append(c["ba_rms"] - a["ba_rms"])
    assert np.std(paired) < 0.2 * np.std(independent)
    assert np.std(controlled) < 0.01 * np.std(independent)


@pytest.mark.parametrize("change, words", [
    (('method = "nsga2"', 'method = "genetic"'), ["design.method", "genetic", "nsga2, sobol, morris, lhs"]),
    (('objectives = ["ba_rms", "dtd_rms"]', 'objectives = ["ba_rms", "comfort"]'), ["design.objectives", "comfort"]),
    (('high = "400 kN/m"', 'high = "4 kN/m"'), ["design.space.model.linear_stiffness", "low must be below high"]),
    (('"model.linear_damping" = {low = 2000.0, high = 30000.0, log = true}',
      '"model.linear_damping" = {low = -2000.0, high = 30000.0}'), ["design.space.model.linear_damping", "not allowed"]),
    (('spring = "linear"', 'spring = "linear"\nlinear_damping = 5000.0'), ["model.linear_damping", "one place only"]),
    (("budget = 48", "budget = 8"), ["design.budget", "population"]),
    (('method = "nsga2"', 'method = "nsga2"\nconstraints = ["stroke <= 0.1"]'), ["design.constraints", "stroke"]),
    (("[design]", '[grid]\n"road.speed" = [5.0, 10.0]\n[design]'), ["[grid] is not allowed"]),
    (('objectives = ["ba_rms", "dtd_rms"]', 'objectives = ["-limit_speed(ba-rms=1)", "limit_speed(wk-rms=1)"]'),
     ["design.objectives", "one limit_speed objective at most"]),
])
def test_bad_design_files_exit_2_naming_the_key_before_any_run(tmp_path, change, words, exits_2):
    path = linear(tmp_path)
    path.write_text(path.read_text().replace(*change))
    exits_2(path, words, ["design", str(path), "--out", str(tmp_path / "out")])


def test_a_charge_pressure_bound_at_or_above_p0_is_refused(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[run]\nseeds = 8\nduration = 2.0\nwarmup = 1.0\n[design]\nobjectives = ["ba_rms"]\nbudget = 8\n'
                    'population = 4\n[design.space]\n"model.charge_pressure" = ["3 MPa", "10 MPa"]\n')
    result = runner.invoke(app, ["design", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2 and "design.space.model.charge_pressure" in result.stderr
    assert "not allowed" in " ".join(result.stderr.split())


def test_front_settings_at_a_bound_of_the_space_are_marked(tmp_path):
    """A setting within 2 % of its range (in the sampled scale: log for these two) of a bound is marked with the
    parameter and the side; the console and the report say how many, so a front set by the search box is seen."""
    from hpsweep.design.methods import at_bound
    from hpsweep.report.design import bound_summary

    design = load_design(linear(tmp_path))
    k, c = design.space
    assert k.bound_of(40e3) == "low" and k.bound_of(400e3) == "high" and k.bound_of(120e3) == ""
    assert k.bound_of(40e3 * (10.0 ** 0.019)) == "low" and k.bound_of(40e3 * (10.0 ** 0.021)) == ""  # 2 % of one decade
    assert at_bound(design, {"linear_stiffness": 41e3, "linear_damping": 29.9e3}) == \
        "linear_stiffness=low, linear_damping=high"
    assert at_bound(design, {"linear_stiffness": 1e5, "linear_damping": 8e3}) == ""
    front = pd.DataFrame({"at_bound": ["linear_stiffness=low", "", "linear_stiffness=low, linear_damping=high"]})
    text = bound_summary(front)
    assert text.startswith("2 of 3 front settings") and "linear_stiffness at its low bound: 2" in text
    assert bound_summary(front.assign(at_bound="")) is None


def test_a_paper_setting_is_dominated_only_beyond_both_intervals(tmp_path):
    """dominated_by names the front settings better on every objective by more than the two estimates' combined
    half-widths: a setting worse by less than that on one objective is not called dominated."""
    from hpsweep.design.methods import dominated_by

    design = load_design(linear(tmp_path))
    front = pd.DataFrame({"ba_rms": [1.0, 1.2], "ba_rms_ci": [0.01, 0.01], "dtd_rms": [0.020, 0.015],
                          "dtd_rms_ci": [1e-4, 1e-4]})
    paper = pd.DataFrame({"ba_rms": [1.3, 1.3, 1.005], "ba_rms_ci": [0.01] * 3, "dtd_rms": [0.025, 0.0155, 0.03],
                          "dtd_rms_ci": [1e-4] * 3})
    assert dominated_by(design, paper, front) == ["#1, #2", "#2", ""]


def test_the_design_command_writes_its_tables_and_report(tmp_path):
    """The file asks for 48 evaluations of 32 seeds x 12 s; the command line's overrides make it 16 of 16 x 3 s."""
    path = linear(tmp_path, population=8, confirm=16)
    flags = ["--budget", "16", "--seeds", "16", "--duration", "3", "--set", "run.warmup=1.0"]
    result = runner.invoke(app, ["design", str(path), "--out", str(tmp_path / "out"), "--workers", "1", *flags])
    assert result.exit_code == 0, result.output
    evaluations = pd.read_parquet(tmp_path / "out" / "evaluations.parquet")
    assert len(evaluations) == 16 and {"linear_stiffness", "linear_damping", "ba_rms", "ba_rms_se", "generation",
                                       "feasible"} <= set(evaluations.columns)
    front = pd.read_parquet(tmp_path / "out" / "front.parquet")
    assert {"ba_rms_ci", "dtd_rms_ci", "ba_rms_search", "at_bound"} <= set(front.columns)
    assert (tmp_path / "out" / "_report" / "conflict.png").stat().st_size > 0
    report = runner.invoke(app, ["report", str(tmp_path / "out")])
    assert report.exit_code == 0 and "report.md" in report.stdout
    assert len(pd.read_parquet(tmp_path / "out" / "evaluations.parquet").columns) > 0
    again = runner.invoke(app, ["design", str(path), "--out", str(tmp_path / "out"), "--workers", "1", *flags])
    assert again.exit_code == 0 and "(kept)" in again.stderr  # nothing recomputed


@pytest.mark.slow
def test_a_design_on_dask_gives_the_local_result(tmp_path):
    pytest.importorskip("dask.distributed")
    design = load_design(linear(tmp_path, budget=16, population=8, seeds=16, confirm=16, duration=3.0))
    local = run_design(design, tmp_path / "local", workers=2)
    dask = run_design(design, tmp_path / "dask", workers=2, executor="dask")
    pd.testing.assert_frame_equal(dask.evaluations, local.evaluations, check_exact=True)
    pd.testing.assert_frame_equal(dask.front, local.front, check_exact=True)


@pytest.mark.slow
def test_ctrl_c_and_the_same_command_again_give_the_uninterrupted_front(tmp_path):
    # A real interrupt: Ctrl-C once the first generation is saved; exit 130 with one line saying what is kept; the
    # same command again continues and ends with the front of an uninterrupted run, bit for bit.
    import os
    import signal
    import subprocess
    import sys
    import time

    path = linear(tmp_path, budget=64, population=8, seeds=32, confirm=32, duration=8.0)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "hpsweep", "design", str(path), "--out", str(out), "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.time() + 120
        # Two saved generations: the first one's progress call (which arms the safe-point path) has surely run.
        while len(list((out / "_batches").glob("batch-*.json"))) < 2 and time.time() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        with __import__("contextlib").suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "run the same command again" in err
    # The count said is what the folder keeps (on 0fe447d an interrupt in the confirmation said 7 of 87).
    from hpsweep.design.store import stored_evaluations

    assert f"interrupted (SIGINT): {stored_evaluations(out)} evaluations are saved" in err and stored_evaluations(out) >= 16
    assert not (out / "front.parquet").exists()
    again = runner.invoke(app, ["design", str(path), "--out", str(out), "--workers", "1"])
    assert again.exit_code == 0, again.output
    whole = run_design(load_design(path), tmp_path / "whole", workers=1)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "front.parquet"), whole.front, check_exact=True)


def test_a_users_file_under_a_designs_name_is_never_deleted(tmp_path):
    # On 0fe447d `hpsweep design` deleted a user's evaluations.parquet (front.parquet, ...) in --out without --force:
    # it checked names, never who wrote the file. Now such a file is refused, with or without --force.
    path = linear(tmp_path, budget=16, population=8, seeds=16, confirm=16, duration=3.0)
    out = tmp_path / "out"
    out.mkdir()
    mine = pd.DataFrame({"my": [1.0, 2.0, 3.0]})
    mine.to_parquet(out / "evaluations.parquet")
    for force in ([], ["--force"]):
        result = runner.invoke(app, ["design", str(path), "--out", str(out), "--workers", "1", *force])
        assert result.exit_code == 2, result.output
        assert "evaluations.parquet, which hpsweep did not write" in " ".join(result.stderr.split())
    assert pd.read_parquet(out / "evaluations.parquet").equals(mine)
    # Its own tables carry their design in the footer, and --force replaces only those.
    done = tmp_path / "done"
    run_design(load_design(path), done, workers=1)
    assert b"hpsweep" in pq.read_schema(done / "evaluations.parquet").metadata
    assert run_design(load_design(path), done, workers=1, force=True).evaluations is not None


def test_a_damaged_batch_is_named_quarantined_and_recomputed(tmp_path):
    # On 0fe447d an edited or NaN metric in _batches/*.json was reused ("kept") and changed the front from 7 settings
    # to 1, exit 0; [] or null exited 1 with a TypeError naming no file, and a re-run never recovered.
    import json

    path = linear(tmp_path, budget=16, population=8, seeds=16, confirm=16, duration=3.0)
    design = load_design(path)
    clean = run_design(design, tmp_path / "clean", workers=1)
    out = tmp_path / "out"
    run_design(design, out, workers=1)
    batch = out / "_batches" / "batch-0000.json"
    sealed = json.loads(batch.read_text())
    assert sealed["format"] == "hpsweep-design-batch/1" and len(sealed["sha256"]) == 64
    edited, nan = json.loads(batch.read_text()), json.loads(batch.read_text())
    edited["rows"][0]["ba_rms"] *= 0.5
    nan["rows"][0]["ba_rms"] = None
    damages = {"edited": json.dumps(edited), "nan": json.dumps(nan), "empty list": "[]", "null": "null",
               "wrong rows": '{"design_hash": "x", "unit_rows": [[1]], "rows": 5}'}
    for n, (damage, text) in enumerate(damages.items(), start=1):
        batch.write_text(text)
        said = []
        again = run_design(design, out, workers=1, on_warning=said.append)
        assert any(str(batch) in s and "_quarantine" in s and "recomputed" in s for s in said), (damage, said)
        pd.testing.assert_frame_equal(again.evaluations, clean.evaluations, check_exact=True)
        pd.testing.assert_frame_equal(again.front, clean.front, check_exact=True)
        assert len(list((out / "_quarantine").iterdir())) == n  # each damaged file kept there, none deleted


def test_a_batch_of_another_cpu_is_reused_within_the_cross_cpu_tolerance(tmp_path):
    # Issue 42: on 0fe447d `hpsweep design sweeps/design-paper.toml` in a fresh clone recomputed the committed study
    # (7 batches rewritten, metrics moved ~2e-10): the method's unit rows are compared bit for bit, and another CPU's
    # arithmetic (pymoo's, numpy's vector paths) moves them in the last bits. A stored batch whose rows are those asked
    # for to 1e-12 is reused, and the method goes on from its rows; one that differs by more is recomputed.
    import json

    from hpsweep.design.store import _sealed

    path = linear(tmp_path, budget=16, population=8, seeds=16, confirm=16, duration=3.0)
    design = load_design(path)
    out = tmp_path / "out"
    clean = run_design(design, out, workers=1)
    batch = out / "_batches" / "batch-0000.json"
    for shift, reused in ((4e-16, True), (1e-9, False)):
        stored = json.loads(batch.read_text())
        stored.pop("format"), stored.pop("sha256")
        stored["unit_rows"] = [[x + shift for x in row] for row in stored["unit_rows"]]
        batch.write_bytes(_sealed(stored))  # another CPU's batch: sealed, rows a little apart
        (out / "front.parquet").unlink()
        computed = []
        again = run_design(design, out, workers=1, on_batch=lambda done, total, now: computed.append(now))
        assert computed[0] is (not reused), shift
        if reused:  # the stored metrics, the stored rows: the same front within the shift
            assert json.loads(batch.read_text())["unit_rows"] == stored["unit_rows"]
            pd.testing.assert_frame_equal(again.front, clean.front, check_exact=False, rtol=1e-12)
            metrics = [c for c in clean.evaluations if c.endswith("_rms")]
            pd.testing.assert_frame_equal(again.evaluations[metrics], clean.evaluations[metrics], check_exact=True)
