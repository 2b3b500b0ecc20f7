"""Golden results: refactors keep every number (issue 14).

For the tiny sphere, rice and Couette scenes (tests/data, with measurements switched on so the
samplers and the analysis run) this records, in tests/data/golden.json:

- layout: the seeded initial arrays (positions, radii, kinds, clump poses), float64;
- state:  the State after N_STEPS steps from that layout with the drive started at t = 0
          (the disc turns, the Couette plates shear), float32;
- run:    a whole `Runner.run` (settle, drive, samples, analysis): every dataset of run.h5 under
          /static, /series, /measure and /snapshots, summary.json and results.json, with the
          wall-clock and path fields removed (see VOLATILE).

Each is stored as sha256 hashes (per array, so a failure names what changed) and, for the layout
and the state, as compact reference arrays (at most REF_ROWS rows each).

How they are compared. Warp compiles CPU kernels with `-march=native` and FP contraction on
(warp 1.19: `fuse_fp=True`, `_resolve_cpu_compiler_flags`), and numpy picks SIMD paths by CPU
at run time, so bits may legitimately differ on another x86 CPU model. The file records the
fingerprint of the machine that wrote it (CPU model and its codegen-relevant flags, OS machine,
Warp, numpy and Python versions):

- same fingerprint: every hash must match, bit for bit;
- other fingerprint: the reference arrays must match within a bound from rounding (the hashes
  are not asserted):
    layout, float64: |a - a_ref| <= 64 eps64 max|a_ref| (a few roundings of each coordinate;
        the fill's accept/reject decisions are not near-ties for these seeds);
    state, float32: |a - a_ref| <= 4 N eps32 max|a_ref| for x, v, w (and the clump/plate
        state): at most four roundings of the largest magnitude per step, accumulated over the
        N steps without amplification, which holds because in the first N steps the loose
        inserted cloud has few contacts (checked: contact count recorded and compared);
  the run goldens (thousands of steps through dense contacts, where rounding differences grow
  exponentially) then check only their structure: the series names and units and the key tree of
  summary.json and results.json (the keys the analysis promises); their values are skipped with
  a message naming both fingerprints.

Measured (2026-12-15, warp 1.19, Xeon with AVX-512): recompiling every kernel for a generic
x86-64 CPU (`wp.config.cpu_compiler_flags = "-target-cpu x86-64"`: no AVX, no FMA) left the state
goldens and all 187 run datasets and documents bit for bit the same; the rule above stays
conservative because numpy's run-time SIMD dispatch and libm can still differ on other CPUs.

Regenerate (only in a commit that means to change results, saying why):

    python tests/test_golden.py --update

Cost: the three runs take a few seconds each on the CPU beyond the kernel compile (shared with
the other tests through Warp's kernel cache).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
GOLDEN = DATA / "golden.json"
N_STEPS = 64
REF_ROWS = 24
EPS32 = float(np.finfo(np.float32).eps)
EPS64 = float(np.finfo(np.float64).eps)

# The scenes: tests/data files with measurements on (so the samplers and analysis run) and no VTK.
MEASURE = {
    "tiny": "measurements:\n  shear_zone: true\n  torque_transient: true\n",
    "tiny_rice": "measurements:\n  shear_zone: true\n  order: true\n  tracers: 0.25\n",
    "tiny_couette": "",  # has measurements: couette: true
}
# shorter than the test scenes where that is cheap and keeps every part of the run; no picture
EDITS = {
    "tiny": [],
    "tiny_rice": [("  checkpoint_every: 0.02\n", "  checkpoint_every: 0.02\n  png: false\n")],
    "tiny_couette": [("    strain: 2.0", "    strain: 1.0")],
}
SCENES = tuple(MEASURE)

# summary.json / results.json fields that depend on the wall clock, the machine or the folder
VOLATILE = {"wall_s", "sphere_steps_per_s", "timings_s", "output", "path", "plots", "picture", "created", "git_hash"}


def scene_text(name: str) -> str:
    text = (DATA / f"{name}.yaml").read_text() + MEASURE[name]
    for old, new in EDITS[name]:
        assert old in text, (name, old)
        text = text.replace(old, new)
    return text.replace("  vtk:\n    every: 0.01\n", "")


def load(name: str):
    from splitcell.scene import parse_scene

    return parse_scene(scene_text(name), DATA / f"{name}.yaml")


# ----------------------------------------------------------------------------- fingerprint


def fingerprint() -> dict:
    """What decides the bits: CPU model and the flags -march=native uses, library versions."""
    import warp as wp

    model, flags = platform.processor(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and model in ("", platform.processor()):
                model = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                break
    except OSError:
        pass
    relevant = ("sse4_2", "avx", "avx2", "fma", "f16c", "bmi2", "avx512f", "avx512dq", "avx512bw", "avx512vl",
                "avx512_bf16", "avx512_fp16", "amx_tile")
    return {
        "machine": platform.machine(),
        "cpu": model,
        "cpu_flags": [f for f in relevant if f in flags],
        "warp": wp.config.version,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


# ----------------------------------------------------------------------------- what is hashed


def _sha(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()[:32]


def _ref(a: np.ndarray) -> list:
    a = np.asarray(a)
    step = max(1, -(-len(a) // REF_ROWS)) if a.ndim else 1
    return (a[::step] if a.ndim else a).astype(np.float64).tolist()


def layout_arrays(name: str) -> dict[str, np.ndarray]:
    from splitcell.simulation import layout

    lay = layout(load(name))
    out = {"x": lay.x, "radius": lay.radius, "kind": lay.kind,
           "cloud_top": np.array(lay.cloud_top), "container_height": np.array(lay.container_height)}
    if lay.bodies is not None:
        out.update({"body_x": lay.bodies.x, "body_q": lay.bodies.q, "body_template": lay.bodies.template_id})
    return out


def state_arrays(name: str) -> dict[str, np.ndarray]:
    from splitcell.simulation import Simulation

    sim = Simulation(load(name), "cpu")
    sim.start_drive(0.0)
    sim.stepper.step(sim.state, sim.contacts, N_STEPS)
    st = sim.state
    out = {"x": st.x.numpy(), "x_lo": st.x_lo.numpy(), "v": st.v.numpy(), "w": st.w.numpy(),
           "contacts": sim.contacts.pair_count.numpy()}
    if sim.model.clump_count:
        out.update({f"body_{k}": getattr(st, f"body_{k}").numpy() for k in ("x", "x_lo", "q", "q_lo", "v", "w")})
    if getattr(st, "plate", None) is not None:
        out["plate"] = st.plate.numpy()
    return out


def _strip(o):
    if isinstance(o, dict):
        return {k: _strip(v) for k, v in o.items() if k not in VOLATILE}
    if isinstance(o, list):
        return [_strip(v) for v in o]
    return o


def _keys(o, prefix=""):
    if isinstance(o, dict):
        return sorted({p for k, v in o.items() for p in [prefix + k, *_keys(v, prefix + k + ".")]})
    return []


def run_outputs(name: str, out: Path) -> dict:
    """Hashes of one whole run's outputs, and their structure."""
    import h5py

    from splitcell.runner import Runner

    Runner(load(name), out, device="cpu", progress=False).run()
    sha, units = {}, {}
    with h5py.File(out / "run.h5", "r") as f:
        def visit(path, obj):
            if isinstance(obj, h5py.Dataset) and path.split("/")[0] in ("static", "series", "measure", "snapshots"):
                sha[path] = _sha(obj[...])
                if path.startswith("series/"):
                    units[path] = str(obj.attrs.get("unit", ""))
        f.visititems(visit)
    docs = {}
    for doc in ("summary.json", "results.json"):
        p = out / doc
        if p.is_file():
            d = _strip(json.loads(p.read_text().replace(str(out), "<run>")))  # the folder is named in places
            docs[doc] = d
            sha[doc] = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:32]
    return {"sha256": sha, "series_units": units, "keys": {k: _keys(v) for k, v in docs.items()}}


def compute(name: str, tmp: Path) -> dict:
    res = {}
    for part, fn in (("layout", layout_arrays), ("state", state_arrays)):
        arrays = fn(name)
        res[part] = {"sha256": {k: _sha(v) for k, v in arrays.items()}, "ref": {k: _ref(v) for k, v in arrays.items()}}
    res["run"] = run_outputs(name, tmp / f"run_{name}")
    return res


# ----------------------------------------------------------------------------- the tests


@pytest.fixture(scope="module")
def golden():
    if not GOLDEN.is_file():
        pytest.fail(f"{GOLDEN} is missing: write it with `python tests/test_golden.py --update`")
    g = json.loads(GOLDEN.read_text())
    g["exact"] = g["fingerprint"] == fingerprint()
    return g


def _compare_arrays(part: str, got: dict, want: dict, exact: bool, tol) -> None:
    assert sorted(got) == sorted(want["sha256"]), f"{part}: arrays {sorted(got)} != {sorted(want['sha256'])}"
    if exact:
        changed = [k for k, a in got.items() if _sha(a) != want["sha256"][k]]
        assert not changed, f"{part}: {changed} changed bit for bit (regenerate only on purpose: python tests/test_golden.py --update)"
        return
    for k, a in got.items():
        ref = np.asarray(want["ref"][k], float)
        a = np.asarray(_ref(a), float)
        assert a.shape == ref.shape, f"{part}.{k}: shape {a.shape} != {ref.shape}"
        if k in ("kind", "body_template", "contacts"):
            np.testing.assert_array_equal(a, ref, err_msg=f"{part}.{k}")
        else:
            # a low part (two-float positions) is bounded on the scale of its high part: a rounding
            # of x by one spacing moves x_lo by that much
            scale = np.asarray(want["ref"][k[:-3]], float) if k.endswith("_lo") else ref
            bound = tol * (np.max(np.abs(scale)) if scale.size else 0.0)
            np.testing.assert_allclose(a, ref, rtol=0, atol=bound, err_msg=f"{part}.{k} (other machine: rounding bound)")


@pytest.mark.parametrize("name", SCENES)
def test_layout_is_golden(golden, name):
    """The seeded layout equals the recorded one (bit for bit on the recording machine, else
    within 64 eps64 of each array's largest magnitude)."""
    _compare_arrays("layout", layout_arrays(name), golden["cases"][name]["layout"], golden["exact"], 64 * EPS64)


@pytest.mark.parametrize("name", SCENES)
def test_state_after_steps_is_golden(golden, name):
    """The State after N_STEPS driven steps equals the recorded one (bit for bit on the recording
    machine, else within 4 N eps32 of each array's largest magnitude)."""
    _compare_arrays("state", state_arrays(name), golden["cases"][name]["state"], golden["exact"], 4 * N_STEPS * EPS32)


@pytest.mark.parametrize("name", SCENES)
def test_run_outputs_are_golden(golden, name, tmp_path):
    """run.h5 datasets, summary.json and results.json of a whole run equal the recorded ones
    (bit for bit on the recording machine; elsewhere their structure: names, units, keys)."""
    got = run_outputs(name, tmp_path / "run")
    want = golden["cases"][name]["run"]
    assert got["series_units"] == want["series_units"], "series columns or units changed"
    assert got["keys"] == want["keys"], "summary.json / results.json keys changed"
    assert sorted(got["sha256"]) == sorted(want["sha256"]), "run.h5 datasets added or removed"
    if not golden["exact"]:
        pytest.skip(f"values recorded on {golden['fingerprint']}, this machine is {fingerprint()}: a chaotic run is "
                    "compared bit for bit only on the recording machine")
    changed = sorted(k for k, v in got["sha256"].items() if want["sha256"][k] != v)
    assert not changed, f"changed: {changed} (regenerate only on purpose: python tests/test_golden.py --update)"


def main(argv: list[str]) -> int:
    import tempfile

    if argv != ["--update"]:
        print(__doc__)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        cases = {name: compute(name, Path(tmp)) for name in SCENES}
    GOLDEN.write_text(json.dumps({"fingerprint": fingerprint(), "n_steps": N_STEPS,
                                  "regenerate": "python tests/test_golden.py --update", "cases": cases}, indent=1) + "\n")
    print(f"wrote {GOLDEN}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
