"""Layers import only downward (ast-based), and numbers cannot change without a RESULTS_VERSION bump."""

import ast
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
# layer and the layers below, never above.
LAYERS = {
    "hpsweep._numba": 0, "hpsweep._version": 0, "hpsweep.errors": 0,
    "hpsweep.core": 1, "hpsweep.physics": 1,
    "hpsweep.params": 2, "hpsweep.metrics": 2, "hpsweep.reference": 2,
    "hpsweep.stats": 3, "hpsweep.road_input": 3, "hpsweep.engine": 3, "hpsweep.vehicle": 3,
    "hpsweep.sweep": 4, "hpsweep.spring": 4, "hpsweep.limit": 4,
    "hpsweep.report": 5,
    "hpsweep.cli": 6, "hpsweep.__main__": 6, "hpsweep": 6,  # the package itself is the public facade
}


def layer(module: str) -> int:
    best = max((k for k in LAYERS if module == k or module.startswith(k + ".")), key=len)
    return LAYERS[best]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> list[tuple[str, int]]:
    """Every hpsweep module imported anywhere in the file (top level or inside functions), with its line."""
    name = module_name(path)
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


def test_the_contract_checker_sees_an_upward_import(tmp_path):
    # The checker itself must be able to fail: a physics module importing the engine is flagged.
    fake = PACKAGE / "physics" / "_contract_probe.py"
    fake.write_text("from ..engine import simulate\n")
    try:
        assert any(layer(t) > layer(module_name(fake)) for t, _ in imports_of(fake))
    finally:
        fake.unlink()


# --- golden regression --------------------------------------------------------------------------------------
# A regression guard, not a correctness test: the hash of a tiny sweep's per-trajectory output, pinned per
# RESULTS_VERSION. A change of numbers without a version bump fails here; a bump must add its hash (and
# regenerate the committed results with results/reproduce.sh). Correctness is what the other tests check.
GOLDEN = {
    5: "d17a9182794b5de08c61df11464cfcae",
    6: "453690f13be9495bef424713728e83ee",
}


def golden_frame(precision: str = "float64") -> pd.DataFrame:
    from hpsweep import Model, Road, Run, simulate

    run = Run(seeds=20, duration=3.0, warmup=1.0, precision=precision)
    frames = []
    for i, (model, road) in enumerate([
        (Model(charge_pressure=3e6), Road(iso_class="E")),
        (Model(strut="physical"), Road(iso_class="F", speed=15.0)),
        (Model(spring="linear", linear_damping=8000.0), Road(cutoff_frequency=None, cutoff_wavenumber=0.01)),
    ]):
        frames.append(simulate(model, road, run).assign(case=i))
    return pd.concat(frames, ignore_index=True)


def frame_digest(frame: pd.DataFrame) -> str:
    numeric = frame.drop(columns="status")
    blob = np.ascontiguousarray(numeric.to_numpy(dtype=np.float64)).tobytes() + "|".join(frame.status.astype(str)).encode()
    return hashlib.sha256(blob + ",".join(numeric.columns).encode()).hexdigest()[:32]


@pytest.mark.skipif(os.environ.get("HPSWEEP_FMA", "1") != "1", reason="the pinned hash is of the FMA build")
def test_golden_hash_is_pinned_to_the_results_version():
    from hpsweep.engine import RESULTS_VERSION

    digest = frame_digest(golden_frame())
    assert RESULTS_VERSION in GOLDEN, f"RESULTS_VERSION {RESULTS_VERSION} has no golden hash; add {digest!r}"
    assert digest == GOLDEN[RESULTS_VERSION], (
        f"the numbers changed (hash {digest}) but RESULTS_VERSION is still {RESULTS_VERSION}: bump it, add the new "
        "hash here and regenerate the committed results (results/reproduce.sh)")


GOLDEN_F32 = {  # the same guard for run.precision = "float32" (values as first pinned)
    6: "06a088fb80a95839e9b1e14d2af817c3",
}


@pytest.mark.skipif(os.environ.get("HPSWEEP_FMA", "1") != "1", reason="the pinned hash is of the FMA build")
def test_float32_golden_hash_is_pinned_to_the_results_version():
    from hpsweep.engine import RESULTS_VERSION

    digest = frame_digest(golden_frame("float32"))
    assert RESULTS_VERSION in GOLDEN_F32, f"RESULTS_VERSION {RESULTS_VERSION} has no float32 hash; add {digest!r}"
    assert digest == GOLDEN_F32[RESULTS_VERSION], (
        f"the float32 numbers changed (hash {digest}) but RESULTS_VERSION is still {RESULTS_VERSION}: bump it")


GOLDEN_VEHICLE = {  # the same guard for the pitch-plane vehicle's kernel (SPEC §5)
    6: "085cf706b789fa3a6d8f32c0f2843524",  # columns in metric_columns order (values as first pinned)
}


def golden_vehicle_frame() -> pd.DataFrame:
    from hpsweep import Road, Run
    from hpsweep.params import PitchPlane
    from hpsweep.vehicle import run_vehicle

    run = Run(seeds=20, duration=3.0, warmup=1.0)
    frames = []
    for i, (vehicle, road) in enumerate([
        (PitchPlane(), Road(iso_class="E")),
        (PitchPlane(body_mass=6000.0, pitch_inertia=9000.0, axle_positions=(1.9, -1.3),
                    axle={"strut": "physical", "unsprung_mass": (500.0, 700.0)}), Road(iso_class="F", speed=15.0)),
    ]):
        out = run_vehicle(vehicle, road, run, 0, 20)
        status = out.pop("status")
        frames.append(pd.DataFrame(out).assign(case=i, status=status.astype(str)))
    return pd.concat(frames, ignore_index=True)


@pytest.mark.skipif(os.environ.get("HPSWEEP_FMA", "1") != "1", reason="the pinned hash is of the FMA build")
def test_golden_vehicle_hash_is_pinned_to_the_results_version():
    from hpsweep.engine import RESULTS_VERSION

    digest = frame_digest(golden_vehicle_frame())
    assert RESULTS_VERSION in GOLDEN_VEHICLE, f"RESULTS_VERSION {RESULTS_VERSION} has no vehicle hash; add {digest!r}"
    assert digest == GOLDEN_VEHICLE[RESULTS_VERSION], (
        f"the vehicle's numbers changed (hash {digest}) but RESULTS_VERSION is still {RESULTS_VERSION}: bump it")


@pytest.mark.parametrize("name", ["pressure", "vehicle"])
def test_committed_results_match_a_fresh_run(name):
    # The first chunk of the committed Table 1 (and vehicle) results, recomputed now, bit for bit; and the committed
    # summary.csv is what the committed parts pool to.
    from hpsweep.stats import summarize
    from hpsweep.sweep import load_sweep
    from hpsweep.sweep.executors import compute_chunk
    from hpsweep.sweep.runner import tasks_for

    folder = ROOT / "results" / name
    manifest = tomllib.loads(__import__("json").loads((folder / "_manifest.json").read_text())["sweep_toml"])
    sweep = load_sweep(ROOT / "sweeps" / f"{name}.toml")
    assert manifest["name"] == sweep.name
    task = next(tasks_for(sweep))
    _, fresh = compute_chunk(task)
    committed = pd.read_parquet(folder / f"part-{task.chunk_id}.parquet")
    pd.testing.assert_frame_equal(fresh.reset_index(drop=True), committed.reset_index(drop=True), check_exact=True,
                                  check_dtype=False, check_categorical=False)
    every = pd.read_parquet(folder)
    summary = summarize(every, ["point", *sweep.swept_columns])
    saved = pd.read_csv(folder / "_report" / "summary.csv")
    for column in ("ba_rms", "sws_rms", "dtd_rms", "ba_rms_ci", "n", "ok"):
        np.testing.assert_allclose(summary[column].to_numpy(float), saved[column].to_numpy(float), rtol=1e-12)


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
