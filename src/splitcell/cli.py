"""Command line: `splitcell validate SCENE`, `splitcell run SCENE [--device] [--out] [--resume]`."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def _err(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def cmd_validate(args: argparse.Namespace) -> int:
    from .scene import SceneError, load_scene

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    from .simulation import SetupError, layout, particle_count, time_step

    try:
        n = particle_count(scene)
        lay = layout(scene) if args.build else None
        ts = time_step(scene, lay.cloud_top if lay else scene.geometry.container_height or 0.1)
    except SetupError as exc:
        return _err(f"{args.scene}: {exc}")
    print(f"{args.scene}: valid scene '{scene.name}': {n} free grains")
    print("  " + ts.describe())
    if lay is not None:  # the cell's pre-run checks that `run` makes (docs/stability.md)
        from .cells import cell_of

        lines, refusal = cell_of(scene).validate(scene, lay, ts)
        for line in lines:
            print("  " + line)
        if refusal is not None:
            return _err(f"{args.scene}: {refusal}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from .scene import SceneError, load_scene

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    from .runner import RunError, Runner, format_summary
    from .simulation import SetupError

    out = Path(args.out) if args.out else Path("runs") / scene.name
    device = args.device or scene.device
    try:
        runner = Runner(
            scene, out, device=device, resume=args.resume, progress=not args.quiet, graphs=False if args.no_graphs else None
        )
        summary = runner.run(max_steps=args.max_steps)
    except (RunError, SetupError) as exc:
        return _err(str(exc))
    if "stopped_at_step" in summary:
        print(f"stopped after --max-steps at step {summary['stopped_at_step']}; continue with --resume (checkpoint in {out})")
        return 0
    print(format_summary(summary))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .export import export_vtk, render_png

    try:
        if not args.png_only:
            print(f"wrote {export_vtk(Path(args.run_dir))}")
        print(f"wrote {render_png(Path(args.run_dir))}")
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        return _err(f"{args.run_dir}: {exc}")
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    from .analysis import AnalysisError, analyze_run
    from .report import format_results

    try:
        res = analyze_run(Path(args.run_dir), reference=args.reference, bands=args.bands, plots=not args.no_plots)
    except (AnalysisError, OSError, KeyError) as exc:
        return _err(f"{args.run_dir}: {exc}")
    print(format_results(res))
    print(f"wrote {Path(args.run_dir) / 'results.json'}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .analysis import AnalysisError, compare_runs

    try:
        out = compare_runs([Path(r) for r in args.run_dirs], Path(args.out))
    except (AnalysisError, OSError, KeyError) as exc:
        return _err(str(exc))
    print(f"compared {len(args.run_dirs)} runs into {args.out}")
    return 0 if out else 1


def cmd_converge(args: argparse.Namespace) -> int:
    from .converge import contact_ladder, observable_ladder, write_tables
    from .runner import RunError, resolve_device
    from .scene import SceneError, load_scene
    from .simulation import SetupError

    try:
        scene = load_scene(args.scene)
        device = resolve_device(args.device or scene.device)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except RunError as exc:
        return _err(str(exc))
    import warp as wp

    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_converge"
    contact = contact_ladder(scene, device=device)
    obs = None
    if not args.contact_only:
        if not scene.measurements.any:
            return _err(f"{args.scene}: the scene lists no measurements; add a measurements: section or use --contact-only")
        try:
            obs = observable_ladder(scene, out, levels=args.levels, device=device, progress=not args.quiet)
        except (RunError, SetupError) as exc:
            return _err(str(exc))
    write_tables(out, contact, obs, f"{device} ({wp.get_device(device).name})")
    print((out / "convergence.md").read_text())
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import main_sweep

    command = "splitcell sweep " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "splitcell sweep"
    return main_sweep(args.scenes, args.out, args.runs, args.device, args.jobs, args.rerun, command)


def cmd_keys(args: argparse.Namespace) -> int:
    from .scene import reference_markdown

    print(reference_markdown())
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="splitcell", description="DEM of the split-bottom shear cell on NVIDIA Warp")
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="check a scene file and report every problem")
    v.add_argument("scene")
    v.add_argument("--build", action="store_true", help="also build the initial fill (checks it fits the container)")
    v.set_defaults(func=cmd_validate)

    r = sub.add_parser("run", help="run a scene: fill, settle, drive the disc; write VTK, HDF5, summary")
    r.add_argument("scene")
    r.add_argument("--device", help="cpu, cuda or cuda:N (default: the scene's device; auto = CUDA if present)")
    r.add_argument("--out", help="output folder (default runs/<scene name>)")
    r.add_argument("--resume", action="store_true", help="continue a killed run from its last checkpoint")
    r.add_argument("--max-steps", type=int, help="stop after this many steps, leaving a checkpoint")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--no-graphs", action="store_true",
        help="launch every step's kernels from Python instead of replaying captured graphs (same results, slower)",
    )
    r.set_defaults(func=cmd_run)

    e = sub.add_parser("export", help="ParaView files from a run's HDF5 snapshots (runs made without pyvista)")
    e.add_argument("run_dir")
    e.add_argument("--png-only", action="store_true", help="only the top-view picture of the last snapshot")
    e.set_defaults(func=cmd_export)

    a = sub.add_parser("analyze", help="the paper's measurements of a finished run: results.json and plots")
    a.add_argument("run_dir")
    a.add_argument("--reference", help="run folder of the mustard-sphere reference for the torque transient")
    a.add_argument("--bands", type=int, help="number of surface bands (default: the scene's, 15)")
    a.add_argument("--no-plots", action="store_true")
    a.set_defaults(func=cmd_analyze)

    w = sub.add_parser("sweep", help="run plane Couette scenes and tabulate theta_av, S, mu against L/d (docs/couette/)")
    w.add_argument("scenes", nargs="+", help="scene files, e.g. scenes/couette/*.yaml")
    w.add_argument("--out", default="docs/couette", help="folder of the table, plots and README")
    w.add_argument("--runs", default="runs/couette", help="folder of the run folders")
    w.add_argument("--device", help="cpu, cuda or cuda:N (default: each scene's)")
    w.add_argument("--jobs", type=int, default=1, help="runs at once (each is its own process)")
    w.add_argument("--rerun", action="store_true", help="rerun scenes whose run folder already has results.json")
    w.set_defaults(func=cmd_sweep)

    c = sub.add_parser("compare", help="gather runs into theta_av against L/d and against S (table and plots)")
    c.add_argument("run_dirs", nargs="+")
    c.add_argument("--out", default="comparison", help="output folder")
    c.set_defaults(func=cmd_compare)

    g = sub.add_parser("converge", help="error against run time: contact level and the scene's observables")
    g.add_argument("scene")
    g.add_argument("--levels", type=int, default=3, help="dt_fraction ladder: the scene's, /2, /4, ...")
    g.add_argument("--out", help="output folder (default runs/<name>_converge)")
    g.add_argument("--device")
    g.add_argument("--contact-only", action="store_true", help="only the head-on impact ladder")
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(func=cmd_converge)

    k = sub.add_parser("keys", help="print the reference of every scene key (Markdown)")
    k.set_defaults(func=cmd_keys)

    args = p.parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
