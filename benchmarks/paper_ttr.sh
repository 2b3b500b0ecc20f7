#!/usr/bin/env bash
# Time to result of the paper's two runs (issue 7, target 3), each on a cold Warp kernel cache
# (compile included), through the normal runner. Run on the GPU machine with splitcell importable:
#
#     bash benchmarks/paper_ttr.sh OUTDIR [RUNDIR]
#
# mustard first (rice34's torque transient is fitted against it: measurements.torque_reference
# ../mustard), then rice34; VTK off (the GPU image has no pyvista). OUTDIR gets ttr_<scene>.json
# (phases, theta_av with errors), <scene>.log and each run's small files (summary.json,
# results.json, plots/); the run folders (with run.h5) stay in RUNDIR (default /tmp/ttr).
set -u
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
OUTDIR="${1:?usage: $0 OUTDIR [RUNDIR]}"
RUNDIR="${2:-/tmp/ttr}"
PY="${PYTHON:-python}"
mkdir -p "$OUTDIR" "$RUNDIR"
for scene in ${SCENES:-mustard rice34}; do
    cache="$RUNDIR/cold_cache_$scene"
    rm -rf "$cache"
    echo "=== $scene (WARP_CACHE_PATH=$cache)"
    WARP_CACHE_PATH="$cache" timeout -k 10 "${TIMEOUT:-400}" "$PY" "$HERE/time_to_result.py" "$REPO/scenes/paper/$scene.yaml" \
        --device "${DEVICE:-cuda:0}" --out "$RUNDIR/$scene" --set outputs.vtk.every=null \
        --json "$OUTDIR/ttr_$scene.json" --quiet > "$OUTDIR/$scene.log" 2>&1
    echo "exit $?"
    tail -n 25 "$OUTDIR/$scene.log"
    mkdir -p "$OUTDIR/$scene"
    cp "$RUNDIR/$scene"/*.json "$OUTDIR/$scene/" 2>/dev/null
    cp -r "$RUNDIR/$scene/plots" "$OUTDIR/$scene/" 2>/dev/null
done
