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
- write: the .npz written to its temporary name and renamed (checkpoint.write_npz, what
  checkpoint.save does; `--savez` also times numpy's np.savez for the same arrays);
- the whole save as the stepping thread sees it: synchronous (checkpoint.save then the backup)
  and background (CheckpointWriter.submit: the host copy; the write overlaps the next steps).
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
    ap.add_argument("--savez", action="store_true", help="also time numpy's np.savez (the writer before issue 19)")
    a = ap.parse_args()
    import warp as wp

    wp.config.quiet = True
    from splitcell import checkpoint, simulation
    from splitcell.io.hdf5 import HDF5Writer
    from splitcell.scene import load_scene
    from splitcell.simulation import Layout
    from splitcell.fill import Bodies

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
    h5.drain()
    h5._file.flush()
    h5_mb = os.path.getsize(out / "run.h5") / 1e6
    ext = dict(step=1, time=0.1, capacity=co.capacity, builds=0, torque_steps=0, scene_yaml="x", phase=1)
    arrays = {**layout_arrays, "profile.sum": np.zeros(40), "profile.count": np.zeros(40),
              "profile.torque_rows": np.zeros((0, 2))}

    def host_copy():
        return checkpoint.host_copy(st, co)

    t_copy = best(host_copy, a.repeat)
    data = checkpoint.collect(host_copy(), co, st, arrays, ext)
    path = out / "checkpoint.npz"
    t_write = best(lambda: checkpoint.write_npz(path, data), a.repeat)
    t_backup = best(h5.backup, a.repeat)
    print(f"\nrun.h5 {h5_mb:.1f} MB; checkpoint.npz {os.path.getsize(path) / 1e6:.1f} MB")
    print(f"host copy of the arrays (GPU: device->host)   {t_copy:7.3f} s")
    print(f"write .npz + rename (checkpoint.write_npz)    {t_write:7.3f} s")
    if a.savez:
        tmp = out / "savez.npz"
        t_savez = best(lambda: np.savez(tmp, **data), a.repeat)
        print(f"np.savez of the same arrays                   {t_savez:7.3f} s")
    print(f"run.h5 -> run.h5.bak (HDF5Writer.backup)      {t_backup:7.3f} s")
    t_sync = best(lambda: (h5.backup(), checkpoint.save(path, state=st, contacts=co, arrays=arrays, extra=ext)), a.repeat)
    print(f"synchronous save (backup + checkpoint.save)   {t_sync:7.3f} s")
    w = checkpoint.CheckpointWriter()
    w.submit(path, state=st, contacts=co, arrays=arrays, extra=ext, after=h5.backup_async())
    w.drain()

    def background():
        w.submit(path, state=st, contacts=co, arrays=arrays, extra=ext, after=h5.backup_async())

    t_bg = best(lambda: (w.drain(), background()), a.repeat)  # the drain waits for the previous one
    w.close()
    print(f"background save, stepping thread's part       {t_bg:7.3f} s (the write runs meanwhile)")
    h5.close()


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
