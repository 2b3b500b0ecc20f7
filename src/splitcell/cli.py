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
        scene = load_scene(args.scene, args.set)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    from .resources import ResourceError, check_memory
    from .simulation import SetupError, layout, particle_count, time_step

    try:
        n = particle_count(scene)
        check_memory(scene, scene.device)  # before the fill allocates anything
        if args.build:
            _warp_messages(args.verbose)
        lay = layout(scene) if args.build else None
        ts = time_step(scene, lay.cloud_top if lay else scene.geometry.container_height or 0.1)
    except (SetupError, ResourceError) as exc:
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
        scene = load_scene(args.scene, args.set)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    _warp_messages(args.verbose)
    from .runner import RunError, Runner, format_summary
    from .simulation import SetupError

    out = Path(args.out) if args.out else Path("runs") / scene.name
    device = args.device or scene.device
    from .resources import ResourceError, check_disk, check_memory
    from .runner import resolve_device

    try:  # before anything is allocated or written (splitcell.resources)
        est = check_memory(scene, resolve_device(device))
        if not args.resume:
            check_disk(scene, out, est)
    except (ResourceError, RunError, SetupError) as exc:
        return _err(f"{args.scene}: {exc}")
    from .lock import LockError, run_lock

    try:
        with run_lock(out):  # a second run into the same --out refuses here (splitcell.lock)
            runner = Runner(
                scene, out, device=device, resume=args.resume, progress=not args.quiet, graphs=False if args.no_graphs else None
            )
            summary = runner.run(max_steps=args.max_steps)
    except (RunError, SetupError, LockError) as exc:
        return _err(str(exc))
    except OSError as exc:  # read-only or full output folder mid-run: the checkpoint and the files written are kept
        what = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return _err(
            f"writing the outputs failed: {what}{exc.strerror or exc}. The last checkpoint and the files already written "
            f"in {out} are kept; free space (or make the folder writable) and continue with --resume"
        )
    if "stopped_at_step" in summary:
        print(f"stopped after --max-steps at step {summary['stopped_at_step']}; continue with --resume (checkpoint in {out})")
        return 0
    print(format_summary(summary))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .cells import cell_named
    from .export import export_vtk
    from .runfolder import cell_of_run

    try:
        if not args.png_only:
            print(f"wrote {export_vtk(Path(args.run_dir))}")
        print(f"wrote {cell_named(cell_of_run(args.run_dir)).picture(Path(args.run_dir))}")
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


def cmd_ensemble(args: argparse.Namespace) -> int:
    from .analysis import AnalysisError, ensemble_runs

    try:
        ens = ensemble_runs([Path(r) for r in args.run_dirs], Path(args.out))
    except (AnalysisError, OSError, KeyError) as exc:
        return _err(str(exc))
    print(f"ensemble of N = {ens['n']} seeds ({', '.join(str(s) for s in ens['seeds'])}): mean +- standard error over seeds")
    for name, v in ens["values"].items():
        print(f"  {name:32s} {v['text']}")
    print(f"wrote {Path(args.out) / 'ensemble.json'}")
    return 0


def cmd_converge(args: argparse.Namespace) -> int:
    from .converge import contact_ladder, observable_ladder, write_tables
    from .runner import RunError, resolve_device
    from .scene import SceneError, load_scene
    from .simulation import SetupError

    try:
        scene = load_scene(args.scene)
        _warp_messages(args.verbose)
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


def cmd_campaign(args: argparse.Namespace) -> int:
    from .campaign import CampaignError, main_campaign

    if (args.campaign is None) == (args.report is None):
        return _err("give a campaign file (splitcell campaign CAMPAIGN.yaml) or --report DIR, not both")
    try:
        return main_campaign(
            args.campaign, report_dir=args.report, out=args.out, scheduler=args.scheduler, workers=args.workers,
            device=args.device, max_steps=args.max_steps, rerun=args.rerun, progress=not args.quiet, validate_only=args.validate,
        )
    except CampaignError as exc:  # a bad file or combination, or Dask missing: nothing ran
        print(str(exc), file=sys.stderr)
        return 2


def cmd_paper(args: argparse.Namespace) -> int:
    from .paper import PaperError, main_paper

    command = f"splitcell paper {' '.join(args.runs)} --out {args.out}" + "".join(
        f" --{name} {v:g}" for name, v, d in (("k", args.k, 3.0), ("neighbour-strain", args.neighbour_strain, 1.0),
                                              ("target", args.target, 0.5), ("check-sigmas", args.check_sigmas, 2.0)) if v != d)
    ref = {}
    for item in args.check_reference or []:
        key, sep, val = item.partition("=")
        try:
            ref[key] = float(val)
        except ValueError:
            return _err(f"--check-reference {item!r}: give KEY=VALUE with a number, e.g. run.dt_fraction=0.1 or "
                        "material.youngs_modulus=5e6 (Pa)")
        if not sep:
            return _err(f"--check-reference {item!r}: give KEY=VALUE, e.g. run.dt_fraction=0.1")
        command += f" --check-reference {item}"
    try:
        return main_paper(args.runs, args.out, k=args.k, neighbour_strain=args.neighbour_strain, target=args.target,
                          label=args.label, command=command + (' --label "..."' if args.label else ""),
                          check_sigmas=args.check_sigmas, check_reference=ref)
    except PaperError as exc:
        return _err(str(exc))


def cmd_keys(args: argparse.Namespace) -> int:
    from .scene import reference_markdown

    print(reference_markdown())
    return 0


def _whole_at_least_one(what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"got {text!r}; allowed: a whole number of {what}, 1 or more") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"got {v}; allowed: a whole number of {what}, 1 or more")
        return v
    return parse


_positive_int = _whole_at_least_one("steps")
_worker_count = _whole_at_least_one("worker processes")


SET_HELP = ("override a scene key, VALUE read as YAML (repeatable): --set drive.omega=0.52 --set fill.seed=2 "
            "--set 'run.duration={strain: 8}'; the run folder's scene records the result")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="splitcell", description="DEM of the split-bottom shear cell on NVIDIA Warp")
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="check a scene file and report every problem")
    v.add_argument("scene")
    v.add_argument("--build", action="store_true", help="also build the initial fill (checks it fits the container)")
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    v.set_defaults(func=cmd_validate)

    r = sub.add_parser("run", help="run a scene: fill, settle, drive the disc; write VTK, HDF5, summary")
    r.add_argument("scene")
    r.add_argument("--device", help="cpu, cuda or cuda:N (default: the scene's device; auto = CUDA if present)")
    r.add_argument("--out", help="output folder (default runs/<scene name>)")
    r.add_argument("--resume", action="store_true", help="continue a killed run from its last checkpoint")
    r.add_argument("--max-steps", type=_positive_int, help="stop after this many steps, leaving a checkpoint")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--no-graphs", action="store_true",
        help="launch every step's kernels from Python instead of replaying captured graphs (same results, slower)",
    )
    r.set_defaults(func=cmd_run)

    e = sub.add_parser("export", help="ParaView files from a run's HDF5 snapshots (runs made without pyvista)")
    e.add_argument("run_dir")
    e.add_argument("--png-only", action="store_true", help="only the cell's picture of the last snapshot (split bottom: top view; plates: side view)")
    e.set_defaults(func=cmd_export)

    a = sub.add_parser("analyze", help="the paper's measurements of a finished run: results.json and plots")
    a.add_argument("run_dir")
    a.add_argument("--reference", help="run folder of the mustard-sphere reference for the torque transient")
    a.add_argument("--bands", type=int, help="number of surface bands (default: the scene's, 15)")
    a.add_argument("--no-plots", action="store_true")
    a.set_defaults(func=cmd_analyze)

    w = sub.add_parser("sweep", help="run the scenes of one cell (a cell with a sweep table) and tabulate theta_av, S, mu against L/d")
    w.add_argument("scenes", nargs="+", help="scene files of one cell, e.g. scenes/<folder>/*.yaml")
    w.add_argument("--out", default=None, help="folder of the table, plots and README (default: docs/<the scenes' folder>)")
    w.add_argument("--runs", default=None, help="folder of the run folders (default: runs/<the scenes' folder>)")
    w.add_argument("--device", help="cpu, cuda or cuda:N (default: each scene's)")
    w.add_argument("--jobs", type=int, default=1, help="runs at once (each is its own process)")
    w.add_argument("--rerun", action="store_true", help="rerun scenes whose run folder already has results.json")
    w.set_defaults(func=cmd_sweep)

    m = sub.add_parser("campaign", help="scenes x overrides x seeds on Dask: every run, then one table and figures (docs/campaigns.md)")
    m.add_argument("campaign", nargs="?", help="campaign file (docs/campaigns.md)")
    m.add_argument("--report", metavar="DIR", help="only regenerate the table and figures from the run folders in DIR")
    m.add_argument("--out", help="folder of the run folders (default: the file's out:, else runs/<name>)")
    m.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    m.add_argument("--workers", type=_worker_count, help="worker processes of the local CPU cluster (default: one per core, at most one per run)")
    m.add_argument("--device", help="cpu, cuda or cuda:N for every run (default: each scene's)")
    m.add_argument("--max-steps", type=_positive_int, help="stop each run after this many steps, leaving a checkpoint (continue by running again)")
    m.add_argument("--rerun", action="store_true", help="run again from the start, also the finished runs")
    m.add_argument("--validate", action="store_true", help="only check every combination and list the runs")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.set_defaults(func=cmd_campaign)

    c = sub.add_parser("compare", help="gather runs into theta_av against L/d and against S (table and plots)")
    c.add_argument("run_dirs", nargs="+")
    c.add_argument("--out", default="comparison", help="output folder")
    c.set_defaults(func=cmd_compare)

    en = sub.add_parser("ensemble", help="combine runs that differ only in fill.seed: mean torque curve and values +- standard error over seeds")
    en.add_argument("run_dirs", nargs="+")
    en.add_argument("--out", default="ensemble", help="output folder (ensemble.json, ensemble_torque.png)")
    en.set_defaults(func=cmd_ensemble)

    g = sub.add_parser("converge", help="error against run time: contact level and the scene's observables")
    g.add_argument("scene")
    g.add_argument("--levels", type=int, default=3, help="dt_fraction ladder: the scene's, /2, /4, ...")
    g.add_argument("--out", help="output folder (default runs/<name>_converge)")
    g.add_argument("--device")
    g.add_argument("--contact-only", action="store_true", help="only the head-on impact ladder")
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(func=cmd_converge)

    pp = sub.add_parser("paper", help="the paper's figure set and claims table from finished runs' results.json (docs/paper.md)")
    pp.add_argument("runs", nargs="+", help="run folders, or folders holding them (a campaign's out:, e.g. runs/paper_figures)")
    pp.add_argument("--out", default="docs/paper", help="output folder (default docs/paper)")
    pp.add_argument("--k", type=float, default=3.0, help="a band enters the rate figures once its steady-window strain is >= k alignment strains (default 3)")
    pp.add_argument("--neighbour-strain", type=float, default=1.0, help="strain per neighbour passed (default 1: displacement d between layers d apart)")
    pp.add_argument("--target", type=float, default=0.5, help="theta_av error (deg) the run-time table aims for (default 0.5)")
    pp.add_argument("--label", help="a line for the README saying where the runs came from")
    pp.add_argument("--check-sigmas", type=float, default=2.0,
                    help="checks of dt, stiffness and compaction dt: insensitive when |z| of variant - reference is within the Student-t "
                         "threshold (seed dof pooled over the check's variants) for the two-sided tail of this many normal sigma (default 2: 4.55%%)")
    pp.add_argument("--check-reference", action="append", metavar="KEY=VALUE",
                    help="the reference run of the checks (default run.dt_fraction=0.1, material.youngs_modulus=5e6 and "
                    "fill.compaction_dt_fraction null, the paper scenes')")
    pp.set_defaults(func=cmd_paper)

    k = sub.add_parser("keys", help="print the reference of every scene key (Markdown)")
    k.set_defaults(func=cmd_keys)

    for sp in sub.choices.values():
        sp.add_argument("--verbose", action="store_true", help="Warp's messages (module loads, init) and tracebacks of internal errors")
    args = p.parse_args(argv)
    verbose = getattr(args, "verbose", False)  # Warp is quieted where it is started (run, converge, validate --build)
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        return _err("interrupted; files written so far are kept (a run continues from its last checkpoint with --resume)")
    except MemoryError:
        return _err("out of memory; reduce the scene (geometry.particle_count or fill_height) or run on a machine with more memory")
    except OSError as exc:  # a file or folder that cannot be read or written (read-only, disk full, missing)
        what = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return _err(f"{what}{exc.strerror or exc}; check the path, its permissions and the free space")
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback only with --verbose
        if verbose:
            raise
        print(f"internal error ({type(exc).__name__}: {exc}); this is a bug in splitcell: rerun with --verbose for the "
              "traceback and report it", file=sys.stderr)
        return 3


def _warp_messages(verbose: bool) -> None:
    """Warp prints its init banner and a "Module ... load on device" line per module: only with --verbose."""
    import warp as wp

    wp.config.quiet = not verbose
    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_WARNING
    if verbose:
        return
    # the native library prints "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver" on
    # every machine without a GPU; a missing device asked for is reported by resolve_device instead
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as cap:
        os.dup2(cap.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        cap.seek(0)
        kept = [ln for ln in cap.read().decode(errors="replace").splitlines() if "NVIDIA CUDA driver" not in ln]
    if kept:
        print("\n".join(kept), file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
