"""Layers import only downward (ast-based), and numbers cannot change without a RESULTS_VERSION bump."""

import ast
import contextlib
import functools
import hashlib
import os
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hpsweep"

# Layer of each module (by dotted-name prefix, longest match wins): a module may import its own
# layer and the layers below, never above. The jitted elementary functions (vecmath) sit below both the
# published equations (physics) and the kernels (core), so that physics never imports core.
LAYERS = {
    "hpsweep._numba": 0, "hpsweep._version": 0, "hpsweep.errors": 0, "hpsweep.vecmath": 0, "hpsweep.coefficients": 0, "hpsweep.structure": 0,
    "hpsweep.physics": 1,
    "hpsweep.core": 2,
    "hpsweep.params": 3, "hpsweep.metrics": 3, "hpsweep.reference": 3, "hpsweep.units": 3, "hpsweep.twin": 3, "hpsweep.bodies": 3,
    "hpsweep.stats": 4, "hpsweep.road_input": 4, "hpsweep.kinds": 4, "hpsweep.engine": 4, "hpsweep.vehicle": 4, "hpsweep.full_vehicle": 4,
    "hpsweep.sweep": 5, "hpsweep.spring": 5, "hpsweep.limit": 5, "hpsweep.design": 5, "hpsweep.calibration": 5,
    "hpsweep.report": 6,
    "hpsweep.exits": 7, "hpsweep.cli": 7, "hpsweep._entry": 7, "hpsweep._precompile": 7, "hpsweep.__main__": 7, "hpsweep": 7,  # the package itself: the facade
}


def layer(module: str) -> int:
    best = max((k for k in LAYERS if module == k or module.startswith(k + ".")), key=len)
    return LAYERS[best]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path, name: str | None = None) -> list[tuple[str, int]]:
    """Every hpsweep module imported anywhere in the file (top level or inside functions), with its line; ``name``:
    the module the file is read as (default: its place in the package)."""
    name = name or module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "hpsweep"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "hpsweep":
                continue
            # "from . import x" may name a submodule: resolve it when it is one.
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                is_module = (ROOT / Path(*sub.split("."))).with_suffix(".py").exists() or (ROOT / Path(*sub.split("."))).is_dir()
                found.append((sub if is_module else target, node.lineno))
    return found


def test_layers_import_only_downward():
    violations = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        if name == "hpsweep":
            continue
        for target, line in imports_of(path):
            if layer(target) > layer(name):
                violations.append(f"{path.relative_to(ROOT)}:{line}: {name} (layer {layer(name)}) imports {target} "
                                  f"(layer {layer(target)})")
    assert not violations, "\n".join(violations)


def import_graph() -> dict[str, set[str]]:
    """Module -> the hpsweep modules it imports (anywhere in the file; a package's ``__init__`` counts as the package)."""
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        graph[name] = {t for t, _ in imports_of(path) if t != name}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), i.e. every import cycle."""
    index, low, stack, on_stack, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycles():
    # Imports inside functions count too: a cycle of deferred imports is still two modules that need each other.
    # The package facade (hpsweep/__init__) imports its public names lazily and is imported by every submodule's
    # parent chain, so it is left out.
    graph = {m: {t for t in targets if t != "hpsweep"} for m, targets in import_graph().items() if m != "hpsweep"}
    assert import_cycles(graph) == []


def test_physics_never_imports_the_kernels():
    graph = import_graph()
    offenders = {m: sorted(t for t in targets if t.startswith("hpsweep.core"))
                 for m, targets in graph.items() if m.startswith("hpsweep.physics")}
    assert not {m: t for m, t in offenders.items() if t}


def test_every_module_has_its_layer():
    # A new top-level module must be placed in LAYERS: falling through to the facade ("hpsweep", the top layer)
    # would let it import anything and make every import of it look upward.
    unplaced = [module_name(p) for p in PACKAGE.rglob("*.py")
                if max((k for k in LAYERS if module_name(p) == k or module_name(p).startswith(k + ".")), key=len) == "hpsweep"
                and module_name(p) != "hpsweep"]
    assert not unplaced, unplaced


def test_the_contract_checker_sees_an_upward_import_and_a_cycle(tmp_path):
    # The checkers themselves must be able to fail: a physics module importing the engine is flagged, and two
    # modules importing each other are a cycle.
    fake = tmp_path / "_contract_probe.py"  # read as if it were hpsweep/physics/_contract_probe.py
    fake.write_text("from ..engine import simulate\n")
    name = "hpsweep.physics._contract_probe"
    assert [(t, layer(t)) for t, _ in imports_of(fake, name)] == [("hpsweep.engine", 4)] and layer(name) == 1
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


# --- golden regression --------------------------------------------------------------------------------------
# A regression guard, not a correctness test: a tiny sweep's per-trajectory output, pinned per RESULTS_VERSION.
# Results are bit-identical on one machine and may differ in the last bits between CPUs (libm, vector code paths).
# So the hash is pinned per CPU (vendor, family, model and the kernels' vector width): on the CPU it was made on it
# must match bit for bit. On every CPU the frame is also compared with the committed copy in tests/golden/ to a
# relative 1e-9 (float64; 1e-5 for float32), far below any Monte Carlo error (a 64-seed CI is ~10 % wide), so a
# change of numbers without a version bump fails on any x86-64 machine. A bump must add its hashes, rewrite the
# golden frames (GOLDEN_WRITE=1 pytest tests/test_architecture.py) and regenerate the committed results
# (results/reproduce.sh). Correctness is what the other tests check.
GOLDEN_DIR = Path(__file__).parent / "golden"
PINNED_CPU = "GenuineIntel family 6 model 167, 512-bit vectors"  # Intel Xeon (Sapphire Rapids flags, AVX-512)
EPYC_CPU = "AuthenticAMD family 23 model 1, 256-bit vectors"  # AMD EPYC (AVX2), the project's other machine
ZEN3_CPU = "AuthenticAMD family 25 model 1, 256-bit vectors"  # AMD EPYC (Zen 3, AVX2): v10's hashes were the EPYC's
GOLDEN = {  # RESULTS_VERSION -> {CPU: hash}
    11: {ZEN3_CPU: "36f90fa8b410cf0f0a8e4aa13fd1e24d"},
    12: {ZEN3_CPU: "03aeb76d0ecb435286b9f3f403a64330"},
}
GOLDEN_F32 = {11: {ZEN3_CPU: "533d67dbd31642ffbf409d27bfda08a0"},  # run.precision = "float32"
              12: {ZEN3_CPU: "8f5956acd12759eb1129be6a7a94d64e"}}
# The pitch-plane kernel's frame has no hybrid and its numbers did not move in v12: v10's hashes hold on every CPU.
_VEHICLE_V10 = {PINNED_CPU: "45679089be128d0bc76a4d31b905f251", EPYC_CPU: "e532ece264b9f1f2486885703af36517",
                ZEN3_CPU: "e532ece264b9f1f2486885703af36517"}
GOLDEN_VEHICLE = {11: _VEHICLE_V10, 12: _VEHICLE_V10}
# v11 moved the quarter car's hybrid (case 3) only and v12 every quarter-car row in its last bits; their float64 and
# float32 hashes on the Xeon and on the older EPYC are to be pinned there (v10's: Xeon 3fba26c5… / 75856595…, EPYC
# 85249bd0… / 6f231d02…, the Zen 3's the same as the EPYC's). Until then those CPUs check the numbers to RTOL against
# the frame.
RTOL = {"float64": 1e-9, "float32": 1e-5}
RESULTS_CPU = ZEN3_CPU  # where the committed results/ were made (regenerated at RESULTS_VERSION 12)
HYBRID_CASE = 3  # golden_frame's semi-active hybrid


def cpu_key(cpuinfo: str | None = None, width: int | None = None) -> str:
    """The CPU the kernels run on, as the golden hashes are keyed: vendor, family, model (of the first processor in
    ``cpuinfo``, default /proc/cpuinfo) and the kernels' vector width [bits] (default this build's); '?' for a field
    the text lacks."""
    from hpsweep._numba import VECTOR_WIDTH

    if cpuinfo is None:
        cpuinfo = ""
        with contextlib.suppress(OSError):
            cpuinfo = Path("/proc/cpuinfo").read_text()
    fields = {}
    for line in cpuinfo.split("\n\n", 1)[0].splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    return (f"{fields.get('vendor_id', '?')} family {fields.get('cpu family', '?')} model {fields.get('model', '?')}, "
            f"{VECTOR_WIDTH if width is None else width}-bit vectors")


@functools.cache
def golden_frame(precision: str = "float64") -> pd.DataFrame:
    """Cases 0-2 are passive (the v6 cases), 3-4 controlled (docs/model.md §7, since v7)."""
    from hpsweep import Model, Road, Run, simulate

    run = Run(seeds=20, duration=3.0, warmup=1.0, precision=precision)
    frames = []
    for i, (model, road) in enumerate([
        (Model(charge_pressure=3e6), Road(iso_class="E")),
        (Model(strut="physical"), Road(iso_class="F", speed=15.0)),
        (Model(spring="linear", linear_damping=8000.0), Road(cutoff_frequency=None, cutoff_wavenumber=0.01)),
        (Model(strut="physical", control="hybrid", valve_time_constant=0.005), Road(iso_class="E")),
        (Model(control="active", control_gain=1e4, actuator_force_limit=3e3), Road(iso_class="F", speed=15.0)),
    ]):
        frames.append(simulate(model, road, run).assign(case=i))
    return pd.concat(frames, ignore_index=True)


@functools.cache
def golden_vehicle_frame() -> pd.DataFrame:
    """Cases 0-1 are passive (the v6 cases), 2 controlled (since v7)."""
    from hpsweep import Road, Run
    from hpsweep.params import PitchPlane
    from hpsweep.vehicle import run_vehicle

    run = Run(seeds=20, duration=3.0, warmup=1.0)
    frames = []
    for i, (vehicle, road) in enumerate([
        (PitchPlane(), Road(iso_class="E")),
        (PitchPlane(body_mass=6000.0, pitch_inertia=9000.0, axle_positions=(1.9, -1.3),
                    axle={"strut": "physical", "unsprung_mass": (500.0, 700.0)}), Road(iso_class="F", speed=15.0)),
        (PitchPlane(axle={"strut": "physical", "control": ("skyhook", "groundhook", "active")}), Road(iso_class="E")),
    ]):
        out = run_vehicle(vehicle, road, run, 0, 20)
        status = out.pop("status")
        frames.append(pd.DataFrame(out).assign(case=i, status=status.astype(str)))
    return pd.concat(frames, ignore_index=True)


def frame_digest(frame: pd.DataFrame) -> str:
    numeric = frame.drop(columns="status")
    blob = np.ascontiguousarray(numeric.to_numpy(dtype=np.float64)).tobytes() + "|".join(frame.status.astype(str)).encode()
    return hashlib.sha256(blob + ",".join(numeric.columns).encode()).hexdigest()[:32]


GOLDEN_CASES = {"float64": (lambda: golden_frame("float64"), GOLDEN, "float64"),
                "float32": (lambda: golden_frame("float32"), GOLDEN_F32, "float32"),
                "vehicle": (golden_vehicle_frame, GOLDEN_VEHICLE, "float64")}


@pytest.mark.skipif(os.environ.get("HPSWEEP_FMA", "1") != "1", reason="the pinned numbers are of the FMA build")
@pytest.mark.parametrize("case", list(GOLDEN_CASES))
def test_golden_numbers_are_pinned_to_the_results_version(case):
    from hpsweep.engine import RESULTS_VERSION

    make, hashes, precision = GOLDEN_CASES[case]
    frame = make()
    path = GOLDEN_DIR / f"v{RESULTS_VERSION}-{case}.parquet"
    if os.environ.get("GOLDEN_WRITE") == "1":
        frame.to_parquet(path)
    assert path.exists(), f"RESULTS_VERSION {RESULTS_VERSION} has no golden frame {path.name}: GOLDEN_WRITE=1"
    pinned = pd.read_parquet(path)
    assert list(frame.columns) == list(pinned.columns) and (frame.status.astype(str) == pinned.status.astype(str)).all()
    numeric = frame.drop(columns="status").to_numpy(float)
    np.testing.assert_allclose(numeric, pinned.drop(columns="status").to_numpy(float), rtol=RTOL[precision], atol=0,
                               err_msg=f"the numbers changed but RESULTS_VERSION is still {RESULTS_VERSION}: bump it")
    digest = frame_digest(frame)
    here = hashes.get(RESULTS_VERSION, {})
    assert here, f"RESULTS_VERSION {RESULTS_VERSION} has no {case} hash; add {{{cpu_key()!r}: {digest!r}}}"
    if cpu_key() in here:
        assert digest == here[cpu_key()], (
            f"the {case} numbers changed in the last bits on {cpu_key()} (hash {digest}) but RESULTS_VERSION is "
            f"still {RESULTS_VERSION}: bump it")


@pytest.mark.skipif(os.environ.get("HPSWEEP_FMA", "1") != "1", reason="the pinned numbers are of the FMA build")
@pytest.mark.parametrize("case", list(GOLDEN_CASES))
def test_the_v9_columns_left_every_v8_number_where_it_was(case):
    # RESULTS_VERSION 9 gave the float32 kernels the linear twin: their twin columns, NaN in v8, have values (within
    # 1e-5 of the float64 ones). Every v8 number is the v9 kernels' output, bit for bit on the CPU it was made on
    # until v12, to RTOL since.
    make, _, precision = GOLDEN_CASES[case]
    frame = make()
    v8 = pd.read_parquet(GOLDEN_DIR / f"v8-{case}.parquet")
    # v11 changed the semi-active hybrid's law (case 3): its rows are no v8 numbers any more
    keep = (v8["case"] != HYBRID_CASE).to_numpy() if "case" in v8.columns else np.ones(len(v8), bool)
    frame, v8 = frame[keep].reset_index(drop=True), v8[keep].reset_index(drop=True)
    new = [c for c in v8.columns if c.startswith("twin_") and precision == "float32"]
    columns = [c for c in v8.columns if c != "status" and c not in new]
    assert (frame.status.astype(str) == v8.status.astype(str)).all()
    # v12 moved the quarter car's last bits (the twin's map, no freezing selects): bit for bit only for the vehicle
    rtol = 0.0 if (cpu_key() == PINNED_CPU and case == "vehicle") else RTOL[precision]
    np.testing.assert_allclose(frame[columns].to_numpy(float), v8[columns].to_numpy(float), rtol=rtol, atol=0)
    assert v8[new].isna().all().all()
    if new:
        np.testing.assert_allclose(frame[new].to_numpy(float), golden_frame("float64")[new][keep].to_numpy(float),
                                   rtol=1e-5)


def test_the_cpu_key_names_this_processor():
    # The key is read from the first processor's block of /proc/cpuinfo ("model name" is not "model"), and every
    # field of this machine's is found: a '?' would key its hashes on nothing.
    from hpsweep._numba import VECTOR_WIDTH

    text = ("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC 7B13\n\n"
            "processor\t: 1\nvendor_id\t: GenuineIntel\ncpu family\t: 6\nmodel\t\t: 167\n")
    assert cpu_key(text, 256) == "AuthenticAMD family 25 model 1, 256-bit vectors"
    assert cpu_key("", 512) == "? family ? model ?, 512-bit vectors"
    key = cpu_key()
    assert "?" not in key, key
    assert key.endswith(f", {VECTOR_WIDTH}-bit vectors")
    vendor = Path("/proc/cpuinfo").read_text().split("vendor_id", 1)[1].split(":", 1)[1].split()[0]
    assert key.startswith(vendor + " family ")


# A summary recomputed from the committed parts on another CPU differs from the committed summary.csv by more than
# its parts do: its control-variate estimates subtract the twin's exact mean squares, sums of congruences of ill-
# conditioned matrices (the W_k filter's poles far from the body's), which move by up to 4e-10 relative when one
# entry of the state matrix moves by an ulp; between the Intel Xeon model 167 and the AMD EPYC the summary of the
# committed vehicle results differed by 8.2e-9 relative. So the estimates compare to 1e-7 relative on every CPU:
# above what the CPUs differ by, and 10^4 below a Monte Carlo CI (the narrowest committed half-width is 1e-3 of its
# estimate). A CI half-width moves more (its control-variate term has the exact value's offset from the controls'
# mean in it: 1.03e-7 relative at one vehicle point when the state matrix's wheel row moved by an ulp); it compares
# to 1e-5, while a 64-seed half-width is itself uncertain by about 9 % (1 / sqrt(2 n)).
SUMMARY_RTOL = {"ba_rms": 1e-7, "sws_rms": 1e-7, "dtd_rms": 1e-7, "ba_rms_plain": 1e-7, "ba_rms_ci": 1e-5,
                "ba_rms_plain_ci": 1e-5, "n": 0.0, "ok": 0.0}


def assert_summary_matches(summary: pd.DataFrame, saved: pd.DataFrame) -> None:
    for column, rtol in SUMMARY_RTOL.items():
        np.testing.assert_allclose(summary[column].to_numpy(float), saved[column].to_numpy(float), rtol=rtol,
                                   atol=0, err_msg=column)


@functools.cache
def committed_and_fresh(name: str):
    """The first chunk of the committed results ``name`` and the same chunk computed now, the summary that every
    committed part pools to (as the report makes it) and the committed summary.csv."""
    from hpsweep.stats import summarize
    from hpsweep.sweep import load_sweep
    from hpsweep.sweep.executors import compute_chunk
    from hpsweep.sweep.runner import tasks_for
    from hpsweep.twin import point_twins

    folder = ROOT / "results" / name
    manifest = tomllib.loads(__import__("json").loads((folder / "_manifest.json").read_text())["sweep_toml"])
    sweep = load_sweep(ROOT / "sweeps" / f"{name}.toml")
    assert manifest["name"] == sweep.name
    task = next(tasks_for(sweep))
    _, fresh = compute_chunk(task)
    committed = pd.read_parquet(folder / f"part-{task.chunk_id}.parquet")
    every = pd.read_parquet(folder)
    summary = summarize(every, ["point", *sweep.swept_columns], twins=point_twins(sweep.points))  # as the report
    return fresh, committed, summary, pd.read_csv(folder / "_report" / "summary.csv")


@pytest.mark.parametrize("name", ["pressure", pytest.param("vehicle", marks=pytest.mark.slow)])
def test_committed_results_match_a_fresh_run(name):
    # The first chunk of the committed Table 1 (and vehicle) results, recomputed now: bit for bit on the CPU they
    # were made on (RESULTS_CPU), to 1e-9 relative elsewhere (see the golden frames above); and the committed summary.csv is
    # what the committed parts pool to (to SUMMARY_RTOL).
    fresh, committed, summary, saved = committed_and_fresh(name)
    exact = cpu_key() == RESULTS_CPU
    pd.testing.assert_frame_equal(fresh.reset_index(drop=True), committed.reset_index(drop=True), check_exact=exact,
                                  rtol=RTOL["float64"], atol=0, check_dtype=False, check_categorical=False)
    assert_summary_matches(summary, saved)


@pytest.mark.parametrize("relative, matches", [(1e-10, True), (1e-6, False)])
def test_the_summary_comparison_takes_cpu_noise_and_refuses_a_change(relative, matches):
    # The tolerance path of the test above, exercised on any CPU: the committed Table 1 summary moved by 1e-10
    # (below what two CPUs differ by) still matches what its parts pool to; moved by 1e-6 (a changed number, still far
    # inside the CI) it does not.
    _, _, summary, saved = committed_and_fresh("pressure")
    moved = saved.copy()
    moved["ba_rms"] = moved["ba_rms"] * (1.0 + relative)
    if matches:
        assert_summary_matches(summary, moved)
    else:
        with pytest.raises(AssertionError, match="ba_rms"):
            assert_summary_matches(summary, moved)


def test_readme_key_table_lists_every_parameter_with_its_unit():
    # The parameter registry (dataclass field metadata) and the README's key table must agree: every field of
    # [model], [road] and [run] has a row, no row names a key that does not exist.
    import re

    from hpsweep.params import Model, Road, Run, parameter_info

    text = (ROOT / "README.md").read_text()
    table = text[text.index("### Sweep files"):text.index("### Results layout")]
    listed = set()
    for line in table.splitlines():
        if not line.startswith("| `"):
            continue
        first_cell = line.split("|")[1]
        section = None
        for key in re.findall(r"`([\w.]+)`", first_cell):
            if "." in key:
                section, key = key.split(".", 1)
            listed.add(f"{section}.{key}")
    from hpsweep.sweep.spec import PARAMETER_INFO  # the keys a sweep file takes: Model, PitchPlane, Road, Run

    fields = {f"{s}.{k}" for s, cls in (("model", Model), ("road", Road), ("run", Run)) for k in parameter_info(cls)}
    fields |= {f"{s}.{k}" for s, info in PARAMETER_INFO.items() for k in info}
    assert listed == fields, (sorted(fields - listed), sorted(listed - fields))


def test_kernel_layouts_are_contiguous_and_pack_by_name():
    # Every slot of each layout starts where the previous one ends, and the sizes add up to the vector's length:
    # no two names share an index (a hand-numbered layout could silently alias two rows).
    from hpsweep.core import kernel, pitch_kernel
    from hpsweep.core.layout import Layout
    from hpsweep.params import MAX_AXLES

    for layout in (kernel.PARAMS, kernel.WORK, pitch_kernel.AXLE, pitch_kernel.PITCH_PARAMS, pitch_kernel.PITCH_WORK):
        at = 0
        for name in layout.names():
            span = layout.span(name)
            assert span.start == at == getattr(layout, name)
            at = span.stop
        assert at == layout.size
    assert kernel.N_WORK == kernel.WORK.size and pitch_kernel.N_PITCH_PARAM == pitch_kernel.PITCH_PARAMS.size
    assert pitch_kernel.MAX_AXLES == MAX_AXLES  # the parameter layer's limit is what the kernel has written out
    small = Layout(a=1, b=3, c=1)
    v = small.new(b=[1.0, 2.0, 3.0], c=7.0)
    assert v.tolist() == [0.0, 1.0, 2.0, 3.0, 7.0]
    with pytest.raises(ValueError, match="slot 'b' holds 3 values"):
        small.new(b=[1.0, 2.0])
    with pytest.raises(AttributeError):
        small.d


def test_kernel_lane_loops_combine_booleans_without_short_circuits():
    # Inside the kernels' lane loops (`for l in range(...)`) a lane's conditions combine with & and | (one style in
    # both kernels): `and` / `or` are short-circuits, i.e. branches that LLVM must turn back into selects to vectorise.
    offenders = []
    for name in ("kernel.py", "pitch_kernel.py"):
        tree = ast.parse((PACKAGE / "core" / name).read_text())
        for loop in (n for n in ast.walk(tree) if isinstance(n, ast.For) and getattr(n.target, "id", None) == "l"):
            offenders += [f"{name}:{n.lineno}" for n in ast.walk(loop) if isinstance(n, ast.BoolOp)]
    assert not offenders, offenders


def test_the_coefficient_records_pack_by_name_and_read_back():
    # A wheel's coefficients are named records (hpsweep.coefficients): a slot of a layout takes only its record, the
    # kernels read it back with the generated reader, and no kernel reads a strut, tyre or controller coefficient at
    # an offset written by hand.
    import re

    import numba

    from hpsweep._numba import record_reader
    from hpsweep.coefficients import ControlCoefficients, StrutCoefficients, TyreCoefficients
    from hpsweep.core.layout import AXLE, PARAMS
    from hpsweep.params import Model
    from hpsweep.physics.control import control_coefficients
    from hpsweep.physics.strut import strut_coefficients

    model = Model(strut="physical", control="skyhook", tyre_section_height=0.3)
    sp, cp, ty = strut_coefficients(model), control_coefficients(model, 1e-3), model.tyre_law(True)
    for layout in (PARAMS, AXLE):
        assert (layout.record("strut"), layout.record("control"), layout.record("tyre")) == (
            StrutCoefficients, ControlCoefficients, TyreCoefficients)
        vector = layout.new(strut=sp, control=cp, tyre=ty)
        assert vector[layout.span("strut")].tolist() == list(sp)
        with pytest.raises(TypeError, match="holds a StrutCoefficients"):
            layout.new(strut=tuple(sp))  # a positional tuple could be in any order
    read = record_reader(StrutCoefficients, np.float32)

    @numba.njit
    def back(prm, base):
        sp = read(prm, base)
        return sp.c_reb, sp.x_top, sp.s_r

    vector = PARAMS.new(strut=sp)
    assert back(vector, PARAMS.strut) == (np.float32(sp.c_reb), np.float32(sp.x_top), np.float32(sp.s_r))
    offsets = re.compile(r"(P_STRUT|P_CONTROL|P_TYRE|A_STRUT|A_CONTROL|A_TYRE|\bs|\bc|\bt)\s*\+\s*\d")
    for name in ("kernel.py", "pitch_kernel.py"):
        found = [line for line in (PACKAGE / "core" / name).read_text().splitlines() if "prm[" in line and
                 offsets.search(line)]
        assert not found, (name, found)
