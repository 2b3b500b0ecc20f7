"""A scene pays only for what it uses: no VTK, measurement or clump code for a plain sphere run."""

import subprocess
import sys
import textwrap
from pathlib import Path

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"

SCRIPT = textwrap.dedent(
    """
    import sys, tempfile
    from pathlib import Path
    from splitcell.scene import parse_scene
    from splitcell.runner import Runner
    text = Path(sys.argv[1]).read_text().replace("    every: 0.01", "    every: null")
    scene = parse_scene(text, sys.argv[1])
    assert scene.outputs.vtk.every is None and not scene.measurements.any
    with tempfile.TemporaryDirectory() as d:
        Runner(scene, Path(d), device="cpu", progress=False).run()
    from splitcell.kernels.clumps import clump_step
    loaded = [k for k in clump_step.module.execs if k[0] is None]
    print("pyvista", "pyvista" in sys.modules)
    print("measure", "splitcell.measure" in sys.modules, "splitcell.analysis" in sys.modules)
    print("clumps", len(loaded))
    """
)


def test_sphere_run_without_outputs_imports_nothing_extra():
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(TINY)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    lines = dict(line.split(" ", 1) for line in out.stdout.strip().splitlines() if line.split(" ", 1)[0] in ("pyvista", "measure", "clumps"))
    assert lines["pyvista"] == "False"  # no VTK asked: pyvista (and VTK) never imported
    assert lines["measure"] == "False False"  # no measurements asked: no sampler, no analysis
    assert lines["clumps"] == "0"  # spheres only: the clump kernel module never compiled or loaded
