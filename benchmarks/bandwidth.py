"""Device memory bandwidth: the ceiling the DEM's memory-bound kernels are measured against.

    python benchmarks/bandwidth.py [--device cuda:0] [--mib 1024] [--reps 20] [--json out.json]

Times `--reps` copies of a float32 array of `--mib` MiB (default 1 GiB) with wp.copy (a
device-to-device memcpy) and with a Warp kernel that copies one float per thread, after two
warm-up copies, wp.synchronize() around the timed loop. GB/s counts the bytes read plus the bytes
written (2 x size per copy), in 1e9 bytes. On the CPU it runs too (use a small --mib).
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import time
from pathlib import Path

import warp as wp


@wp.kernel
def copy_kernel(src: wp.array(dtype=float), dst: wp.array(dtype=float)):
    i = wp.tid()
    dst[i] = src[i]


def timed(fn, reps: int) -> float:
    for _ in range(2):
        fn()
    wp.synchronize()
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0" if wp.is_cuda_available() else "cpu")
    ap.add_argument("--mib", type=float, default=1024.0, help="array size, MiB")
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--json", help="output JSON path")
    a = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    dev = wp.get_device(a.device)
    n = int(a.mib * 2**20) // 4
    nbytes = 4 * n
    src = wp.full(n, 1.0, dtype=float, device=dev)
    dst = wp.zeros(n, dtype=float, device=dev)
    t_memcpy = timed(lambda: wp.copy(dst, src), a.reps)
    t_kernel = timed(lambda: wp.launch(copy_kernel, dim=n, inputs=[src, dst], device=dev), a.reps)
    moved = 2.0 * nbytes * a.reps
    rec = {
        "benchmark": "bandwidth",
        "device": a.device,
        "device_name": dev.name,
        "host": platform.node(),
        "date": datetime.date.today().isoformat(),
        "warp_version": wp.config.version,
        "array_bytes": nbytes,
        "reps": a.reps,
        "memcpy_s": t_memcpy,
        "memcpy_GB_s": moved / t_memcpy / 1e9,
        "kernel_copy_s": t_kernel,
        "kernel_copy_GB_s": moved / t_kernel / 1e9,
        "definition": "GB/s = (bytes read + bytes written) / time, 1 GB = 1e9 bytes; wp.copy (memcpy D2D) and a one-float-per-thread Warp kernel",
    }
    if dev.is_cuda:
        rec["total_memory_bytes"] = int(dev.total_memory)
    out = json.dumps(rec, indent=2)
    print(out)
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(out)


if __name__ == "__main__":
    main()
