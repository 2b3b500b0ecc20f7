"""Host cost of one checkpoint of a paper-sized state (issue 19): which arrays, how many bytes,
and the time of each step of Runner._save on this machine's CPU and disk.

    python benchmarks/checkpoint_cost.py scenes/paper/rice34.yaml [--out DIR] [--repeat 3] [--h5-mb 40]

Builds the scene's Simulation on the CPU without stepping (the fill is cached in
DIR/layout.npz), so the arrays have the real sizes and dtypes (Contacts at its initial capacity
of 16 slots, as in the H200 rice34 run: 139 MB of springs). run.h5 is made from the scene's
/static datasets (what Runner._static writes) plus --h5-mb of incompressible bytes standing for
the series and measurement tables written up to a mid-run checkpoint. Times (wall, best of
--repeat):

- host copy: every State/Contacts array copied to host memory (on a GPU this is the
  device-to-host copy; here a memcpy, what the background checkpoint's synchronous part costs);
- backup: run.h5 copied to run.h5.bak (flush, copyfile, rename);
- write: the .npz written to its temporary name by np.savez (stored, not compressed) and
  renamed (checkpoint.write_npz);
- the whole save as the stepping thread sees it: before (backup, np.savez, rename) and now
  (CheckpointWriter.submit: the tickets, the host copy and the queue; the write and the backup
  overlap the next steps), and now from submit to the file in place.
"""

import argparse
import os
import pathlib
import time

import numpy as np


def best(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--out", default="/tmp/ckpt_cost")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--h5-mb", type=float, default=40.0)
    a = ap.parse_args()
    import warp as wp

    wp.config.quiet = True
    from splitcell import checkpoint, simulation
    from splitcell.io.hdf5 import HDF5Writer
    from splitcell.scene import load_scene
    from splitcell.grains import Bodies, Layout

    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = load_scene(a.scene)
    cache = out / "layout.npz"
    if cache.is_file():
        r = np.load(cache)
        lay = Layout(r["x"], r["radius"], r["kind"], float(r["cloud_top"]), float(r["container_height"]),
                     Bodies(r["bx"], r["bq"], r["bt"]) if "bx" in r else None)
    else:
        t = time.perf_counter()
        lay = simulation.layout(sc)
        print(f"fill: {time.perf_counter() - t:.1f} s")
        extra = {} if lay.bodies is None else dict(bx=lay.bodies.x, bq=lay.bodies.q, bt=lay.bodies.template_id)
        np.savez(cache, x=lay.x, radius=lay.radius, kind=lay.kind, cloud_top=lay.cloud_top,
                 container_height=lay.container_height, **extra)
    sim = simulation.Simulation(sc, "cpu", lay)
    st, co = sim.state, sim.contacts
    print(f"{sim.model.sphere_count} spheres, {sim.model.clump_count} clumps, {sim.model.wall_count} walls, "
          f"neighbour capacity {co.capacity}")
    rows = [(f"state.{k}", getattr(st, k).numpy()) for k in st.arrays]
    rows += [(f"contacts.{k}", getattr(co, k).numpy()) for k in co.arrays]
    layout_arrays = {"layout.x": lay.x, "layout.radius": lay.radius, "layout.kind": lay.kind}
    if lay.bodies is not None:
        layout_arrays.update({"layout.body_x": lay.bodies.x, "layout.body_q": lay.bodies.q,
                              "layout.body_template": lay.bodies.template_id})
    rows += list(layout_arrays.items())
    total = sum(v.nbytes for _, v in rows)
    print(f"\n{'array':24s} {'dtype':8s} {'shape':>16s} {'MB':>8s}")
    for k, v in sorted(rows, key=lambda kv: -kv[1].nbytes):
        print(f"{k:24s} {str(v.dtype):8s} {str(v.shape):>16s} {v.nbytes / 1e6:8.2f}")
    print(f"{'total':24s} {'':8s} {'':>16s} {total / 1e6:8.2f}")

    # run.h5 as at a mid-run checkpoint: the static datasets plus incompressible table bytes
    h5 = HDF5Writer(out / "run.h5", static=_static(sim), provenance={}, series={"t": "s"}, asynchronous=True)
    h5._require_open().create_dataset("measure_stand_in", data=np.random.default_rng(0).integers(
        0, 255, int(a.h5_mb * 1e6), dtype=np.uint8))
    h5._file.flush()
    h5_mb = os.path.getsize(out / "run.h5") / 1e6
    ext = dict(step=1, time=0.1, capacity=co.capacity, builds=0, torque_steps=0, scene_yaml="x", phase=1)
    arrays = {**layout_arrays, "profile.sum": np.zeros(40), "profile.count": np.zeros(40),
              "profile.torque_rows": np.zeros((0, 2))}
    path = out / "checkpoint.npz"
    w = checkpoint.CheckpointWriter()
    t_copy = best(lambda: w._copy(st, co), a.repeat)
    data = checkpoint.collect(checkpoint.host_arrays(st, co), co, st, arrays, ext)
    t_write = best(lambda: checkpoint.write_npz(path, data), a.repeat)
    tmp = out / "checkpoint.npz.tmp.npz"
    t_backup = best(h5.backup, a.repeat)
    # before issue 19 (runner._save): run.h5 backup, then np.savez of the arrays and the rename, all in the stepping thread
    t_before = best(lambda: (h5.backup(), np.savez(tmp, **checkpoint.collect(checkpoint.host_arrays(st, co), co, st,
                                                                            arrays, ext)), os.replace(tmp, path)), a.repeat)

    def background():  # what the stepping thread does now (runner._save): tickets, host copy, queue
        w.submit(path, state=st, contacts=co, arrays=arrays, extra=ext, after=[h5.backup_ticket()])

    ts_part, ts_all = [], []
    for _ in range(a.repeat):
        t = time.perf_counter()
        background()
        ts_part.append(time.perf_counter() - t)
        w.drain()
        ts_all.append(time.perf_counter() - t)
    w.close()
    h5.close()
    print(f"\nrun.h5 {h5_mb:.1f} MB; checkpoint.npz {os.path.getsize(path) / 1e6:.1f} MB (best of {a.repeat}, wall s)")
    print(f"host copy into the writer's buffers (GPU: device->host)   {t_copy:7.3f}")
    print(f"np.savez + rename (checkpoint.write_npz)                   {t_write:7.3f}")
    print(f"run.h5 -> run.h5.bak (HDF5Writer.backup)                   {t_backup:7.3f}")
    print(f"before: backup + np.savez + rename, in the stepping thread {t_before:7.3f}")
    print(f"now: the stepping thread's part (copy, queue)              {min(ts_part):7.3f}")
    print(f"now: submit to the file in place (the background's whole)  {min(ts_all):7.3f}")


def _static(sim) -> dict:
    """What Runner._static writes into /static (the per-sphere arrays dominate)."""
    m = sim.model
    members = len(m.host_clumps["owner"]) if m.clump_count else 0
    st = {
        "radius": (m.host_radius.astype(np.float32), "m"),
        "mass": (m.host_mass.astype(np.float32), "kg"),
        "kind": (m.host_kind.astype(np.uint8), "1"),
        "initial_position": (m.host_x0[members:].astype(np.float32), "m"),
    }
    if m.clump_count:
        c = m.host_clumps
        st.update({"clump_mass": (c["mass"], "kg"), "clump_inertia": (c["inertia"], "kg m^2"),
                   "clump_template": (c["template_id"], "1"), "clump_member_start": (c["start"], "1"),
                   "clump_member_offset": (c["offset"].astype(np.float32), "m")})
    return st


if __name__ == "__main__":
    main()
