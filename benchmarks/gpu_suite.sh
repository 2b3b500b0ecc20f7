#!/usr/bin/env bash
# GPU benchmark suite for issue 7 (GPU performance). Run on the GPU machine from anywhere, with
# PYTHONPATH (or an installed splitcell) already set:
#
#     bash benchmarks/gpu_suite.sh [OUTDIR]          # OUTDIR defaults to $OUT
#
# Items, in order, each under its own `timeout` (the suite goes on when one fails or times out):
#   nvidia_smi   nvidia-smi -q | head -n 60                        -> nvidia_smi.txt
#   bandwidth    benchmarks/bandwidth.py (1 GiB float32 copies)    -> bandwidth.json
#   graph_probe  benchmarks/graph_probe.py                         -> graph_probe.json (what a conditional graph body accepts)
#   agreement    benchmarks/gpu_cpu_agreement.py --json            -> agreement.json (also warms the kernel cache)
#   mustard, mustard_split, mustard_full: the paper cell eager, and with graph replay in either mode
#   bed_0.2M, bed_1M, bed_4M, rice_1M
#                benchmarks/bench_throughput.py --profile          -> thr_<name>.json
# Every item's stdout and stderr go to OUTDIR/<item>.log; OUTDIR/status.txt lists each item's
# exit status and wall time; a summary table is printed at the end.
#
# Expected times on one H100/H200 (estimated from BENCHMARKS.md, ~5.5e8 sphere-steps/s; the
# fill layout runs on the host): bed_0.2M ~15 s, bed_1M ~35 s, bed_4M ~60 s, rice_1M ~60 s,
# agreement ~30-90 s on a fresh machine (CPU and CUDA kernel compilation). The per-item
# timeouts below are caps, not budgets; their sum exceeds 10 minutes, so on a machine with a
# per-command limit run the items in two calls with ITEMS=... .
#
# Environment (all optional):
#   PYTHON      interpreter (default: python)
#   DEVICE      cuda:0 (default) or cpu
#   ITEMS       space-separated subset of: nvidia_smi bandwidth graph_probe agreement mustard mustard_split
#               mustard_full bed_0.2M bed_1M bed_4M rice_1M
#   SMOKE=1     CPU smoke test of the script itself: tiny scenes, few steps, a 64 MiB bandwidth array
#   STEPS_<name>, SETTLE_<name>, TIMEOUT_<name>   per-scene overrides, <name> with . -> _ (e.g. STEPS_bed_0_2M)
#   PROFILE_STEPS   steps under the kernel profiler (default 200)

set -u
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
OUTDIR="${1:-${OUT:-}}"
if [ -z "$OUTDIR" ]; then
    echo "usage: $0 OUTDIR   (or set \$OUT)" >&2
    exit 2
fi
mkdir -p "$OUTDIR"
OUTDIR="$(cd "$OUTDIR" && pwd)"
PY="${PYTHON:-python}"
DEVICE="${DEVICE:-cuda:0}"
PROFILE_STEPS="${PROFILE_STEPS:-200}"
SMOKE="${SMOKE:-0}"
ITEMS="${ITEMS:-nvidia_smi bandwidth graph_probe agreement mustard mustard_split mustard_full bed_0.2M bed_1M bed_4M rice_1M}"
STATUS="$OUTDIR/status.txt"
: > "$STATUS"

# name|scene|steps|settle time (s)|timeout (s)|extra bench arguments
# mustard: the paper cell, as the earlier records in BENCHMARKS.md (settle 0.15 s from a random
# cloud), eager and with CUDA graph replay in each mode (solver.Stepper: "split", the CUDA default,
# rebuilds between replays; "full" rebuilds inside the graph, which failed to instantiate on an H100
# on 2026-12-14: the bench then falls back to eager with a warning). The beds start on a
# face-centred cubic lattice (packing ~0.66) and settle 0.03 s (4M: 0.1 s, its 30 layers take
# longer to close their gaps); rice_1M falls from a loose cloud (0.16 s) and settles 0.3 s (at
# 0.17 s it was still falling: 2026-12-14). The beds and rice run with the device's default
# stepping. Steps are multiples of 64 (one graph replay).
if [ "$SMOKE" = "1" ]; then
    DEVICE="${DEVICE_SMOKE:-cpu}"
    SCENES="bed_0.2M|$REPO/tests/data/tiny.yaml|20|0.001|300
bed_1M|$REPO/tests/data/tiny.yaml|20|0.001|300
bed_4M|$REPO/tests/data/tiny.yaml|20|0.001|300
rice_1M|$REPO/tests/data/tiny_rice.yaml|20|0.001|300"
    BW_ARGS="--mib 64 --reps 3"
    PROFILE_STEPS=20
else
    SCENES="mustard|$REPO/scenes/paper/mustard.yaml|6016|0.15|150|--no-graphs
mustard_split|$REPO/scenes/paper/mustard.yaml|6016|0.15|150|--graphs --graph-mode split
mustard_full|$REPO/scenes/paper/mustard.yaml|6016|0.15|150|--graphs --graph-mode full
bed_0.2M|$HERE/scenes/bed_0.2M.yaml|3008|0.03|120
bed_1M|$HERE/scenes/bed_1M.yaml|2048|0.03|150
bed_4M|$HERE/scenes/bed_4M.yaml|512|0.1|240
rice_1M|$HERE/scenes/rice_1M.yaml|2048|0.3|240"
    BW_ARGS="--mib 1024 --reps 20"
fi

want() { case " $ITEMS " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }

# run_item NAME TIMEOUT CMD...: log to OUTDIR/NAME.log, record status, never stop the suite
run_item() {
    local name="$1" limit="$2"
    shift 2
    local t0 t1 rc
    echo "=== $name (timeout ${limit}s): $*"
    t0=$(date +%s.%N)
    timeout -k 10 "$limit" "$@" > "$OUTDIR/$name.log" 2>&1
    rc=$?
    t1=$(date +%s.%N)
    local wall
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
    local what="ok"
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then what="TIMEOUT"; elif [ "$rc" -ne 0 ]; then what="FAILED"; fi
    printf '%-12s %-8s rc=%-4s %8ss\n' "$name" "$what" "$rc" "$wall" | tee -a "$STATUS"
    if [ "$rc" -ne 0 ]; then tail -n 5 "$OUTDIR/$name.log" | sed 's/^/    | /'; fi
    return 0
}

{
    echo "date: $(date -Is)"
    echo "host: $(hostname)"
    echo "repo: $REPO"
    echo "git: $(git -C "$REPO" rev-parse HEAD 2>/dev/null || echo none) $(git -C "$REPO" status --porcelain --untracked-files=no 2>/dev/null | wc -l | tr -d ' ') modified files"
    echo "python: $($PY --version 2>&1)"
    echo "device: $DEVICE  smoke: $SMOKE  items: $ITEMS"
} | tee "$OUTDIR/suite_info.txt"

if want nvidia_smi; then
    run_item nvidia_smi 30 bash -c 'nvidia-smi -q | head -n 60; exit "${PIPESTATUS[0]}"'
    cp "$OUTDIR/nvidia_smi.log" "$OUTDIR/nvidia_smi.txt" 2>/dev/null
fi
if want bandwidth; then
    # shellcheck disable=SC2086
    run_item bandwidth 120 "$PY" "$HERE/bandwidth.py" --device "$DEVICE" $BW_ARGS --json "$OUTDIR/bandwidth.json"
fi
if want graph_probe; then
    run_item graph_probe 300 "$PY" "$HERE/graph_probe.py" --device "$DEVICE" --json "$OUTDIR/graph_probe.json"
fi
if want agreement; then
    run_item agreement 300 "$PY" "$HERE/gpu_cpu_agreement.py" --json "$OUTDIR/agreement.json"
fi
while IFS='|' read -r name scene steps settle limit extra; do
    [ -z "$name" ] && continue
    want "$name" || continue
    key="${name//./_}"
    s_var="STEPS_$key" e_var="SETTLE_$key" t_var="TIMEOUT_$key"
    steps="${!s_var:-$steps}"
    settle="${!e_var:-$settle}"
    limit="${!t_var:-$limit}"
    run_item "thr_$name" "$limit" "$PY" "$HERE/bench_throughput.py" "$scene" --device "$DEVICE" \
        --steps "$steps" --settle-time "$settle" --profile --profile-steps "$PROFILE_STEPS" \
        --json "$OUTDIR/thr_$name.json" ${extra:-}
done <<< "$SCENES"

echo
echo "=== status"
cat "$STATUS"
echo
echo "=== summary ($OUTDIR)"
"$PY" - "$OUTDIR" <<'EOF'
import json, sys
from pathlib import Path

out = Path(sys.argv[1])
rows = []
for p in sorted(out.glob("*.json")):
    try:
        r = json.loads(p.read_text())
    except (OSError, ValueError):
        print(f"{p.name}: unreadable")
        continue
    b = r.get("benchmark")
    if b == "throughput":
        sps = r.get("sphere_steps_per_s")
        bps = r.get("bytes_per_sphere")
        bed = r.get("bed_before_timing") or {}
        extra = ""
        if r.get("clumps"):
            extra = f"  {r['clumps']} clumps, {r.get('member_sphere_steps_per_s', 0):.3e} member-sphere-steps/s"
        pk = bed.get("packing_fraction_est")
        rows.append(
            f"{p.stem[4:]:14s} {r.get('spheres', 0):>10,d} {sps or 0:>12.3e} {r.get('steps_per_s', 0):>9.1f} "
            f"{(f'{bps:.0f}' if bps else '-'):>8s} {r.get('contacts_per_sphere_at_end') or 0:>6.2f} "
            f"{(f'{pk:.3f}' if pk else '-'):>6s} {r.get('settle_time_s', 0):>7.3f} {str(r.get('graph_mode') or 'eager'):>6s} {r.get('device_name', '?')}{extra}"
        )
    elif b == "bandwidth":
        print(f"bandwidth: {r.get('memcpy_GB_s', 0):.0f} GB/s memcpy, {r.get('kernel_copy_GB_s', 0):.0f} GB/s kernel copy "
              f"(read+write, {r.get('array_bytes', 0) / 2**30:.2f} GiB, {r.get('device_name')})")
    elif b == "graph_probe":
        print("graph probes: " + ", ".join(f"{q['probe']} {'ok' if q['ok'] else 'FAIL'}" for q in r.get("probes", [])))
    elif b == "gpu_cpu_agreement":
        a = r.get("after_50") or {}
        print(f"agreement: after 50 steps max dx/d {a.get('max_dx_over_d')}, max dv/vmax {a.get('max_dv_over_vmax')} ({r.get('device_name')})")
if rows:
    print(f"{'item':14s} {'spheres':>10s} {'sph-step/s':>12s} {'steps/s':>9s} {'B/sph':>8s} {'z':>6s} {'phi':>6s} {'settle':>7s} {'mode':>6s} device")
    print("\n".join(rows))
    print("(z: contacts per sphere at the end of the timed steps; phi: packing estimate before them; settle: s of untimed settling)")
else:
    print("no throughput records")
EOF
exit 0
