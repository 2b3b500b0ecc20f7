"""`splitcell campaign CAMPAIGN.yaml`: grids of scenes x overrides x seeds on Dask distributed.

A campaign file names scene files, overrides of any scene key path (`set:` one value, `grid:` a
list of values whose Cartesian product is taken) and `seeds:` (fill.seed values). Every
combination is validated as a scene before anything runs (`plan`); each is then one run, the
ordinary `Runner` of `splitcell run` into OUT/<run id> (resumed from its checkpoint where one
exists), as one Dask task. Finished runs (summary.json, and results.json where the scene measures)
are skipped; a worker lost mid-run has its task rescheduled by the scheduler (Dask's
allowed-failures, `retries:`); a sample whose `measurements.torque_reference` names a scene of
the campaign (the mustard reference) gets that run's folder as its reference and a task
dependency on it. A failed run is reported and the others go on. At the end `report` gathers
every run folder into one table (per run and averaged over seeds, each value with its error)
and the figures; `splitcell campaign --report DIR` regenerates them from the folders alone.

Dask is imported only here and only when runs are executed: the base install does not need it
(`pip install "splitcell[campaign]"`). docs/campaigns.md describes the file and the clusters.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import itertools
import json
import math
import os
import re
import socket
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .cells import CELLS, cell_of_results
from .scene import Scene, SceneError, _describe, _LineLoader, _line_of, _value_at, scene_to_yaml
from .scene import set_key as _set_path

RUN_INFO = "campaign_run.json"  # written into each run folder: what the run is within its campaign
ATTEMPTS = "campaign.log"  # one JSON line per start and end of the run's task (worker, resumed, status)
INSTALL_HINT = 'pip install "splitcell[campaign]"'


class CampaignError(Exception):
    """Every problem of a campaign file and of its combinations, ready to print (exit status 2)."""

    def __init__(self, path: str | Path, problems: list[str], header: str | None = None):
        self.path = str(path)
        self.problems = problems
        head = header or f"{self.path}: {len(problems)} problem(s)"
        super().__init__(head + "\n" + "\n".join(f"  - {p}" for p in problems))


# ------------------------------------------------------------------------------- the schema


KeyPath = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]+))*$")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SceneEntry(_Strict):
    """One scene file of the campaign, with overrides of its own."""

    scene: str = Field(description="path of a scene file, relative to the campaign file")
    set: dict[KeyPath, Any] = Field(default_factory=dict, description="key path -> value, for this scene's runs only")
    grid: dict[KeyPath, list[Any]] = Field(default_factory=dict, description="key path -> values, for this scene's runs only")


class Campaign(_Strict):
    """A grid of runs: every scene x every combination of the grid values x every seed."""

    name: str = Field(description="short name of the campaign")
    description: str = Field("", description="what the campaign is for")
    scenes: Annotated[list[str | SceneEntry], Field(min_length=1)] = Field(
        description="scene files (relative to the campaign file), or entries {scene, set, grid}"
    )
    set: dict[KeyPath, Any] = Field(default_factory=dict, description="key path -> value applied to every run (e.g. run.duration.strain)")
    grid: dict[KeyPath, list[Any]] = Field(
        default_factory=dict, description="key path -> list of values (e.g. drive.omega: [1.05, 2.1, 4.2]); the Cartesian product is run"
    )
    seeds: Annotated[list[int], Field(min_length=1)] | None = Field(None, description="fill.seed values (default: each scene's own)")
    out: str | None = Field(None, description="folder of the run folders, relative to the campaign file (default runs/<name> in the working directory)")
    device: str | None = Field(None, description="cpu, cuda or cuda:N for every run (default: each scene's device)")
    retries: Annotated[int, Field(ge=0, le=20)] = Field(
        3, description="how often a run is restarted after its worker was lost (Dask's allowed-failures); it resumes from its checkpoint"
    )

    @field_validator("grid")
    @classmethod
    def _nonempty(cls, v: dict) -> dict:
        for k, vals in v.items():
            if not vals:
                raise ValueError(f"grid {k}: give at least one value")
        return v

    @model_validator(mode="after")
    def _check(self) -> Campaign:
        if self.seeds is not None and ("fill.seed" in self.grid or "fill.seed" in self.set):
            raise ValueError("fill.seed is set both by seeds: and by set:/grid:; keep one")
        return self


# ------------------------------------------------------------------------------- the plan


@dataclass
class PlannedRun:
    id: str
    scene_file: str
    scene_name: str
    overrides: dict[str, Any]  # key path -> value (set, grid, seed), in the order applied
    grid_values: dict[str, Any]  # the campaign-level grid values and the seed (to match a reference)
    scene: Scene | None = None
    yaml_text: str = ""
    reference: str | None = None  # run id of the torque reference
    is_reference: bool = False
    device: str | None = None  # --device / the campaign's device: passed to the Runner as `splitcell run --device` does

    def info(self) -> dict:
        return {"id": self.id, "scene_file": self.scene_file, "scene": self.scene_name, "overrides": self.overrides,
                "reference": self.reference, "is_reference": self.is_reference}


@dataclass
class Plan:
    campaign: Campaign
    path: Path
    out: Path
    runs: list[PlannedRun] = field(default_factory=list)


def _load_yaml(path: Path) -> Any:
    try:
        return yaml.load(path.read_text(), Loader=_LineLoader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"line {mark.line + 1}: " if mark else ""
        raise CampaignError(path, [f"{where}YAML syntax error: {getattr(exc, 'problem', None) or exc}"]) from None


def load_campaign(path: str | Path, data: Any = None) -> tuple[Campaign, Any]:
    """Read and validate a campaign file (or `data`, the campaign as a mapping, e.g. from
    `splitcell sweep`); raise CampaignError listing every problem (key path and line)."""
    p = Path(path)
    if data is None:
        if not p.is_file():
            raise CampaignError(p, [f"campaign file not found: {p}"])
        data = _load_yaml(p)
    if not isinstance(data, dict):
        raise CampaignError(p, ["the file must be a YAML mapping (name, scenes, set, grid, seeds, ...)"])
    try:
        return Campaign.model_validate(data), data
    except ValidationError as exc:
        probs = []
        for e in exc.errors():
            loc = tuple(x for x in e["loc"] if not (isinstance(x, str) and ("[" in x or x.startswith("function-"))))
            line = _line_of(data, loc)
            where = f"line {line}: " if line else ""
            keypath = ".".join(str(x) for x in loc) or "(top level)"
            msg = e["msg"].removeprefix("Value error, ")
            if e["type"] == "extra_forbidden":
                parent = SceneEntry if len(loc) >= 3 and loc[0] == "scenes" else Campaign
                msg = f"unknown key '{loc[-1]}'; allowed keys here: {', '.join(parent.model_fields)}"
            elif e["type"] == "string_pattern_mismatch":
                msg = "not a key path: give dotted scene keys such as drive.omega or particles.aspect_ratio"
            elif e["type"] == "missing":
                msg = "required key is missing"
            found, value = _value_at(data, loc)
            shown = f"got {value!r}; " if found and not isinstance(value, (dict, list)) and e["type"] != "string_pattern_mismatch" else ""
            probs.append(f"{where}{keypath}: {shown}{msg}")
        raise CampaignError(p, probs) from None


def _fmt_value(v: Any) -> str:
    s = f"{v:g}" if isinstance(v, float) else str(v)
    return re.sub(r"[^A-Za-z0-9._+-]", "_", s)


def _override_line(data: Any, section: tuple, key: str, index: int | None = None) -> int | None:
    """Line in the campaign file of an override (section: ("set",), ("grid",), ("scenes", i, "grid"), ...)."""
    loc = section + (key,) + ((index,) if index is not None else ())
    return _line_of(data, loc)


def plan(path: str | Path, *, out: str | Path | None = None, device: str | None = None, data: Any = None) -> Plan:
    """Expand a campaign file (or `data`, a campaign mapping whose relative paths are taken from
    path's folder) into its runs and validate every one as a scene.

    Raises CampaignError with every problem of the file and of every bad combination (key path,
    value, the line in the campaign or scene file), before anything runs."""
    from .simulation import SetupError, particle_count, time_step

    cpath = Path(path)
    camp, cdata = load_campaign(cpath, data)
    base = cpath.parent
    out_p = Path(out) if out is not None else (base / camp.out if camp.out else Path("runs") / camp.name)
    device = device or camp.device
    if device is not None and not re.fullmatch(r"auto|cpu|cuda(:[0-9]+)?", device):
        raise CampaignError(cpath, [f"device {device!r}: give auto, cpu, cuda or cuda:N"])
    problems: dict[str, list[str]] = {}  # message -> run ids
    file_problems: list[str] = []
    runs: list[PlannedRun] = []
    combos = 0
    gkeys = list(camp.grid)
    seeds = camp.seeds or [None]
    for si, entry in enumerate(camp.scenes):
        entry = SceneEntry(scene=entry) if isinstance(entry, str) else entry
        sloc = ("scenes", si) if isinstance(cdata["scenes"][si], str) else ("scenes", si, "scene")
        spath = Path(entry.scene) if Path(entry.scene).is_absolute() else base / entry.scene
        sline = _line_of(cdata, sloc)
        if not spath.is_file():
            file_problems.append(f"line {sline}: scenes.{si}: scene file not found: {spath}")
            continue
        try:
            sdata = yaml.load(spath.read_text(), Loader=_LineLoader)  # noqa: S506
        except yaml.YAMLError as exc:
            file_problems.append(f"{spath}: YAML syntax error: {exc}")
            continue
        if not isinstance(sdata, dict):
            file_problems.append(f"{spath}: not a YAML mapping of scene keys")
            continue
        name = str(camp.set.get("name", entry.set.get("name", sdata.get("name", spath.stem))))  # `set: {name: ...}` renames
        # (key path, values, where the values are in the campaign file)
        axes: list[tuple[str, list, tuple]] = [(k, v, ("grid",)) for k, v in camp.grid.items()]
        axes += [(k, v, ("scenes", si, "grid")) for k, v in entry.grid.items()]
        fixed = [(k, v, ("set",)) for k, v in camp.set.items()] + [(k, v, ("scenes", si, "set")) for k, v in entry.set.items()]
        for combo in itertools.product(*[range(len(v)) for _, v, _ in axes], range(len(seeds))):
            *gi, seed_i = combo
            combos += 1
            seed = seeds[seed_i]
            ov: dict[str, Any] = {}
            origin: dict[str, str] = {}  # key path -> "campaign line N"
            for k, v, sec in fixed:
                ov[k] = v
                origin[k] = f"{cpath} line {_override_line(cdata, sec, k)}: {'.'.join(map(str, sec))}.{k} = {v!r}"
            for (k, vals, sec), i in zip(axes, gi):
                ov[k] = vals[i]
                origin[k] = f"{cpath} line {_override_line(cdata, sec, k, i)}: {'.'.join(map(str, sec))}.{k} = {vals[i]!r}"
            if seed is not None:
                ov["fill.seed"] = seed
                origin["fill.seed"] = f"{cpath} line {_line_of(cdata, ('seeds', seed_i))}: seeds = {seed}"
            rid = name + "".join(f"__{k}={_fmt_value(vals[i])}" for (k, vals, _), i in zip(axes, gi))
            rid += f"__seed={seed}" if seed is not None else ""
            gv = {k: camp.grid[k][i] for k, i in zip(gkeys, gi[: len(gkeys)])}
            gv["fill.seed"] = seed
            pr = PlannedRun(rid, str(spath), name, ov, gv, device=device)
            data = copy.deepcopy(sdata)
            bad = False
            for k, v in ov.items():
                try:
                    _set_path(data, k, v)
                except (KeyError, AttributeError, TypeError) as exc:
                    problems.setdefault(f"{origin[k]}: cannot set {k} in {spath}: {exc}", []).append(rid)
                    bad = True
            if bad:
                continue
            pr.scene = _validate(data, spath, ov, origin, rid, problems)
            if pr.scene is not None:
                try:
                    particle_count(pr.scene)
                    time_step(pr.scene, pr.scene.geometry.container_height or 0.1)
                except SetupError as exc:
                    problems.setdefault(f"{spath} with {_ov_text(ov)}: {exc}", []).append(rid)
                    pr.scene = None
            runs.append(pr)
    seen: dict[str, int] = {}
    for r in runs:
        seen[r.id] = seen.get(r.id, 0) + 1
    for rid, n in seen.items():
        if n > 1:
            file_problems.append(f"run id {rid} occurs {n} times (two scenes with the same name?): give the scenes distinct names")
    if not file_problems and not problems:
        _link_references(runs, problems)
    for r in runs:
        if r.scene is None:
            continue
        r.yaml_text = scene_to_yaml(r.scene)
        d = out_p / r.id
        if (d / "scene.yaml").is_file() and (d / "checkpoint.npz").is_file() and (d / "scene.yaml").read_text() != r.yaml_text:
            problems.setdefault(
                f"{d} holds a run of another scene (its scene.yaml differs from this combination's): "
                "move the folder away, or give the campaign another out:", []).append(r.id)
    if file_problems or problems:
        msgs = list(file_problems)
        bad_ids = set()
        for msg, ids in problems.items():
            bad_ids.update(ids)
            shown = ", ".join(ids[:4]) + (f", ... ({len(ids)} in all)" if len(ids) > 4 else "")
            msgs.append(f"{msg}  [{'run' if len(ids) == 1 else 'runs'} {shown}]")
        head = f"{cpath}: {len(msgs)} problem(s)" + (f" in {len(bad_ids)} of {combos} combinations" if bad_ids else "") + "; nothing was run"
        raise CampaignError(cpath, msgs, header=head)
    return Plan(camp, cpath, out_p, runs)


def _ov_text(ov: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in ov.items()) or "no overrides"


def _validate(data, spath: Path, ov: dict, origin: dict, rid: str, problems: dict) -> Scene | None:
    try:
        scene = Scene.model_validate(data)
    except ValidationError as exc:
        for e in exc.errors():
            msg = _describe(e, data)
            loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-"))))
            hit = [k for k in ov if loc == k or loc.startswith(k + ".") or k.startswith(loc + ".")]
            if hit:  # the problem is (in) an override: point at the campaign file
                msg = f"{origin[hit[0]]}: " + re.sub(r"^line \d+: ", "", msg) + f" (scene {spath})"
            else:  # a line of the scene file (a check across keys may come from an override too)
                msg = f"{spath}" + (f" (with {_ov_text(ov)})" if ov else "") + f": {msg}"
            problems.setdefault(msg, []).append(rid)
        return None
    for i, wall in enumerate(scene.geometry.extra_walls):  # relative STL paths are taken from the scene file (as load_scene)
        stl = Path(wall.stl)
        if not stl.is_absolute():
            stl = spath.parent / stl
        if not stl.is_file():
            problems.setdefault(f"{spath}: geometry.extra_walls.{i}.stl: file not found: {stl}", []).append(rid)
            return None
        wall.stl = str(stl.resolve())
    return scene


def _link_references(runs: list[PlannedRun], problems: dict) -> None:
    """A run whose measurements.torque_reference names a scene of the campaign (by its last path
    part, as scenes/paper: `../mustard`) subtracts that scene's run with the same campaign-grid
    values and seed: its torque_reference becomes ../<that run's id> (run folders are siblings)."""
    by_name: dict[str, list[PlannedRun]] = {}
    for r in runs:
        by_name.setdefault(r.scene_name, []).append(r)
    for r in runs:
        if r.scene is None or not r.scene.measurements.torque_reference:
            continue
        ref_name = Path(r.scene.measurements.torque_reference).name
        cands = [c for c in by_name.get(ref_name, []) if c.grid_values == r.grid_values and c.scene is not None]
        if not by_name.get(ref_name):
            continue  # a reference outside the campaign: left as the scene gives it (relative to the run folder)
        if len(cands) != 1:
            problems.setdefault(
                f"{r.scene_file}: measurements.torque_reference names scene '{ref_name}' of the campaign, which has "
                f"{len(cands)} runs with the same grid values and seed ({_ov_text(r.grid_values)}); give the reference "
                "scene no grid of its own", []).append(r.id)
            continue
        ref = cands[0]
        if ref.scene.measurements.torque_reference:
            problems.setdefault(f"{ref.scene_file}: the torque reference '{ref_name}' has a reference itself; remove it", []).append(ref.id)
            continue
        ref.is_reference = True
        r.reference = ref.id
        meas = r.scene.measurements.model_copy(update={"torque_reference": f"../{ref.id}"})
        r.scene = r.scene.model_copy(update={"measurements": meas})


# ------------------------------------------------------------------------------- one run (a Dask task)


def is_done(run_dir: Path) -> bool:
    """A run is finished when summary.json exists and, for a scene that measures, results.json."""
    d = Path(run_dir)
    if not (d / "summary.json").is_file():
        return False
    try:
        measures = Scene.model_validate(yaml.safe_load((d / "scene.yaml").read_text())).measurements.any
    except (OSError, ValidationError, yaml.YAMLError):
        measures = True
    return not measures or (d / "results.json").is_file()


def _log(run_dir: Path, **event) -> None:
    event["time"] = time.time()
    with open(run_dir / ATTEMPTS, "a") as fh:
        fh.write(json.dumps(event) + "\n")


def run_task(spec: dict, *after: Any) -> dict:
    """Run (or resume) one planned run in its folder; the Dask task. `after` holds the results of
    the tasks it waits for (its torque reference); it runs whatever they returned.

    Problems of the run itself (an unstable scene, a guard stop, a bad checkpoint) come back as
    status "failed" with the message; only a lost worker makes the scheduler run it again."""
    from .runner import RunError, Runner
    from .scene import parse_scene
    from .simulation import SetupError

    d = Path(spec["dir"])
    d.mkdir(parents=True, exist_ok=True)
    resume = (d / "checkpoint.npz").is_file()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    _log(d, event="start", worker=worker, resume=resume)
    t0 = time.perf_counter()
    res = {"id": spec["id"], "dir": str(d), "worker": worker, "resumed": resume}
    try:
        scene = parse_scene(spec["scene_yaml"], d / "scene.yaml")
        with open(d / "run.log", "a") as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            summary = Runner(scene, d, device=spec["device"] or scene.device, resume=resume, progress=False).run(
                max_steps=spec.get("max_steps"))
        res["status"] = "stopped" if "stopped_at_step" in summary else "done"
        if res["status"] == "stopped":
            res["error"] = f"stopped after --max-steps at step {summary['stopped_at_step']}"
    except (RunError, SetupError, SceneError, OSError) as exc:
        res.update(status="failed", error=str(exc))
    except Exception as exc:  # noqa: BLE001 - reported, and the campaign goes on
        res.update(status="failed", error=f"{type(exc).__name__}: {exc} ({traceback.format_exc(limit=-1).strip().splitlines()[-2].strip()})")
    res["wall_s"] = time.perf_counter() - t0
    _log(d, event="end", worker=worker, status=res["status"], error=res.get("error"), wall_s=res["wall_s"])
    return res


# ------------------------------------------------------------------------------- the cluster


def _cuda_count(plan_: Plan) -> int:
    if all(r.scene.device == "cpu" for r in plan_.runs):
        return 0
    try:
        import warp as wp

        wp.config.quiet = True
        return wp.get_cuda_device_count()
    except Exception:  # noqa: BLE001 - no Warp CUDA here
        return 0


@contextlib.contextmanager
def open_client(plan_: Plan, *, scheduler: str | None, workers: int | None, todo: int):
    """A Dask client: on --scheduler ADDRESS, else a LocalCUDACluster (one worker per GPU) where
    several GPUs are present and dask-cuda is installed, else a LocalCluster of CPU processes (one
    thread each; one worker on a single-GPU machine)."""
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise CampaignError(plan_.path, [f"campaigns run on Dask distributed, which is not installed: {INSTALL_HINT}"]) from None
    if scheduler:
        with Client(scheduler) as client:
            yield client, f"scheduler {scheduler}"
        return
    gpus = _cuda_count(plan_)
    with dask.config.set(cluster_config(plan_.campaign.retries)):
        if gpus > 1:
            try:
                from dask_cuda import LocalCUDACluster
            except ImportError:
                print(f"campaign: {gpus} GPUs but dask-cuda is not installed (pip install dask-cuda): one worker on the first GPU",
                      file=sys.stderr)
            else:
                with LocalCUDACluster(threads_per_worker=1) as cluster, Client(cluster) as client:
                    for r in plan_.runs:  # each worker sees its own GPU as cuda:0 (CUDA_VISIBLE_DEVICES)
                        if (r.device or r.scene.device) != "cpu":
                            r.device = "cuda"
                    yield client, f"LocalCUDACluster, one worker per GPU ({gpus})"
                return
        n = workers or (1 if gpus else max(1, min(todo, os.cpu_count() or 1)))
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True) as cluster, Client(cluster) as client:
            yield client, f"LocalCluster, {n} worker process(es)" + (" on one GPU" if gpus == 1 else "")


def cluster_config(retries: int) -> dict:
    """Dask settings of the clusters the campaign starts: a task whose worker is lost is run again
    up to `retries` times (allowed-failures), and a worker holds only the task it runs (saturation
    1.0: no task queued behind it, so a free worker takes the next run and "running" counts runs)."""
    return {"distributed.scheduler.allowed-failures": retries, "distributed.scheduler.worker-saturation": 1.0}


# ------------------------------------------------------------------------------- execution


def _write_info(plan_: Plan, r: PlannedRun) -> None:
    d = plan_.out / r.id
    d.mkdir(parents=True, exist_ok=True)
    if not (d / "scene.yaml").is_file() or (d / "scene.yaml").read_text() != r.yaml_text:
        (d / "scene.yaml").write_text(r.yaml_text)
    info = r.info() | {"campaign": plan_.campaign.name, "campaign_file": str(plan_.path)}
    (d / RUN_INFO).write_text(json.dumps(info, indent=1, default=str))


def execute(plan_: Plan, *, client=None, scheduler: str | None = None, workers: int | None = None,
            max_steps: int | None = None, rerun: bool = False, progress: bool = True, poll_s: float = 1.0) -> dict[str, dict]:
    """Submit every run not yet finished and wait for them all; returns {run id: task result}."""
    results: dict[str, dict] = {}
    todo = []
    for r in plan_.runs:
        if not rerun and is_done(plan_.out / r.id):
            results[r.id] = {"id": r.id, "status": "skipped", "dir": str(plan_.out / r.id)}
        else:
            todo.append(r)
    print(f"campaign {plan_.campaign.name}: {len(plan_.runs)} runs in {plan_.out}: "
          f"{len(plan_.runs) - len(todo)} finished (skipped), {len(todo)} to run")
    for r in plan_.runs:
        _write_info(plan_, r)
    if rerun:  # from the start: without checkpoint and summary (a run retried after a lost worker then resumes)
        for r in todo:
            for f in ("checkpoint.npz", "summary.json", "results.json"):
                (plan_.out / r.id / f).unlink(missing_ok=True)
    if not todo:
        return results
    ctx = contextlib.nullcontext((client, "the given client")) if client is not None else open_client(
        plan_, scheduler=scheduler, workers=workers, todo=len(todo))
    with ctx as (cl, what):
        print(f"campaign: {what}; dashboard {_dashboard(cl)}")
        futures = {}
        token = f"{time.time():.0f}"
        order = sorted(todo, key=lambda r: not r.is_reference)  # references first: their futures exist for the samples
        for r in order:
            spec = {"id": r.id, "dir": str((plan_.out / r.id).resolve()), "scene_yaml": r.yaml_text,
                    "device": r.device, "max_steps": max_steps}
            deps = [futures[r.reference]] if r.reference in futures else []
            futures[r.id] = cl.submit(run_task, spec, *deps, key=f"splitcell-run-{r.id}-{token}", pure=False)
        _wait(cl, futures, results, progress=progress, poll_s=poll_s)
    return results


def _dashboard(client) -> str:
    """The dashboard's address (its pages need bokeh where the scheduler runs)."""
    import importlib.util

    link = getattr(client, "dashboard_link", None) or "n/a"
    return link + ("" if importlib.util.find_spec("bokeh") else " (without bokeh here it shows only: pip install bokeh)")


def _wait(client, futures: dict, results: dict, *, progress: bool, poll_s: float) -> None:
    from distributed import wait
    from tqdm import tqdm

    keys = {f.key: rid for rid, f in futures.items()}
    pending = dict(futures)
    walls: list[float] = []
    failed = 0
    bar = tqdm(total=len(futures), unit="run", desc="campaign", disable=None if progress else True, file=sys.stderr, dynamic_ncols=True)
    quiet_bar = bar.disable  # no bar (--quiet, or stderr not a terminal): a closing line instead
    t0 = time.perf_counter()
    try:
        while pending:
            for rid, f in list(pending.items()):
                if f.status == "finished":
                    res = f.result()
                elif f.status in ("error", "cancelled"):
                    exc = f.exception() if f.status == "error" else "cancelled"
                    res = {"id": rid, "status": "failed", "error": f"{type(exc).__name__}: {exc}" if not isinstance(exc, str) else exc,
                           "dir": None}
                else:
                    continue
                pending.pop(rid)
                results[rid] = res
                if res["status"] == "failed":
                    failed += 1
                    tqdm.write(f"campaign: FAILED {rid}: {res.get('error')}" + (f" (log: {res['dir']}/run.log)" if res.get("dir") else ""),
                               file=sys.stderr)
                else:
                    walls.append(res.get("wall_s") or 0.0)
                    tqdm.write(f"campaign: {res['status']} {rid} in {res.get('wall_s', 0):.1f} s"
                               + (" (resumed from its checkpoint)" if res.get("resumed") else ""), file=sys.stderr)
                bar.update(1)
            try:
                proc = client.processing()
                running = sum(1 for ks in proc.values() for k in ks if k in keys)
            except Exception:  # noqa: BLE001 - a scheduler that does not answer: no count this time
                running = -1
            busy = max(1, running)
            eta = (sum(walls) / len(walls)) * len(pending) / busy if walls and pending else None
            bar.set_postfix_str(f"running {running if running >= 0 else '?'}, failed {failed}"
                                + (f", ETA {eta:.0f} s" if eta is not None else ""), refresh=True)
            if pending:  # until one more finishes, or poll_s for the progress line
                with contextlib.suppress(TimeoutError):
                    wait(list(pending.values()), timeout=poll_s, return_when="FIRST_COMPLETED")
    finally:
        bar.close()
    if quiet_bar:
        print(f"campaign: {len(futures)} runs in {time.perf_counter() - t0:.0f} s, {failed} failed")


# ------------------------------------------------------------------------------- the report


VALUE_COLUMNS = [  # (column, error column): every value of the table carries its error; the cells' first
    *(col for cell in CELLS.values() for col in cell.report_columns),
    ("M_inf_Nm", "M_inf_err"), ("M_inf_corrected_Nm", "M_inf_corrected_err"), ("gamma_trans", "gamma_trans_err"),
    ("M_max_over_M_inf", "M_max_over_M_inf_err"), ("M_max_measured", "M_max_measured_err"),
    ("drive_torque_Nm", "drive_torque_err"),
]
UNITS = {"theta_av_deg": "deg", "S": "1", "D": "1", "inertial_number": "1", "mu_wall": "1", "M_inf_Nm": "N m", "M_inf_corrected_Nm": "N m", "M_max_measured": "1",
         "gamma_trans": "1 (strain)", "M_max_over_M_inf": "1", "drive_torque_Nm": "N m", "aspect_ratio": "1 (L/d)", "wall_s": "s"}


def _q(sec: dict | None, key: str) -> tuple[Any, Any]:
    q = (sec or {}).get(key)
    return (q.get("value"), q.get("error")) if isinstance(q, dict) else (None, None)


def run_row(run_dir: Path) -> dict:
    """One row of the table from a run folder: campaign_run.json, results.json (analysed here if
    missing and the run finished), summary.json. Reuses the rows of `splitcell compare` and sweep."""
    from .analysis import AnalysisError, _compare_row, analyze_run

    d = Path(run_dir)
    info = json.loads((d / RUN_INFO).read_text()) if (d / RUN_INFO).is_file() else {"id": d.name, "overrides": {}}
    row: dict[str, Any] = {"run": info.get("id", d.name), "scene": info.get("scene"), "status": "not finished", "reference": info.get("reference")}
    row["overrides"] = info.get("overrides") or {}
    summ = json.loads((d / "summary.json").read_text()) if (d / "summary.json").is_file() else None
    res = json.loads((d / "results.json").read_text()) if (d / "results.json").is_file() else None
    if res is None and summ is not None and (d / "run.h5").is_file():
        try:
            res = analyze_run(d, plots=False)
        except (AnalysisError, OSError, KeyError) as exc:
            row["status"] = f"analysis failed: {exc}"
    if summ is not None:
        row["status"] = "done"
        row["drive_torque_Nm"], row["drive_torque_err"] = _q(summ, "drive_torque_Nm")
        row["wall_s"] = summ.get("wall_s")
        row["device"] = summ.get("device")
    if res is not None:
        cmp_ = _compare_row(res, d)
        row.update({k: v for k, v in cmp_.items() if k not in ("run", "scene")})
        row["scene"] = row["scene"] or res.get("scene")
        row.update(cell_of_results(res).report_row(res))
        tq = res.get("torque") or {}
        row["M_inf_Nm"], row["M_inf_err"] = _q(tq, "M_inf_Nm")
        row["gamma_trans"], row["gamma_trans_err"] = _q(tq, "gamma_trans")
        row["M_max_over_M_inf"], row["M_max_over_M_inf_err"] = _q(tq, "M_max_over_M_inf")
        row["M_inf_corrected_Nm"], row["M_inf_corrected_err"] = _q(tq, "M_inf_corrected_Nm")
        row["M_max_measured"], row["M_max_measured_err"] = _q(tq, "M_max_measured")
    if row.get("aspect_ratio") is None and (d / "scene.yaml").is_file():
        sc = yaml.safe_load((d / "scene.yaml").read_text()) or {}
        row["aspect_ratio"] = (sc.get("particles") or {}).get("aspect_ratio") or (1.0 if (sc.get("particles") or {}).get("shape", "sphere") == "sphere" else None)
    return row


def _group_key(row: dict) -> tuple:
    ov = {k: v for k, v in row["overrides"].items() if k != "fill.seed"}
    return (row.get("scene"), json.dumps(ov, sort_keys=True, default=str))


def aggregate(rows: list[dict]) -> list[dict]:
    """Rows averaged over seeds (same scene and overrides). Where the group's runs are distinct
    seeds of one point (two or more): mean +- standard error over the seeds (transient.ensemble_value,
    the same as `splitcell ensemble`), <column>_n the number of seeds with a value. Otherwise (one
    run, or runs without distinct seeds): inverse-variance weighted mean, error the larger of the
    internal error and the scatter / sqrt(n) (analysis._wmean)."""
    from .analysis import _wmean
    from .transient import ensemble_value

    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["status"] == "done":
            groups.setdefault(_group_key(r), []).append(r)
    out = []
    for (scene, _), rs in groups.items():
        a: dict[str, Any] = {"scene": scene, "overrides": {k: v for k, v in rs[0]["overrides"].items() if k != "fill.seed"},
                             "seeds": [r["overrides"].get("fill.seed") for r in rs], "runs": [r["run"] for r in rs],
                             "aspect_ratio": rs[0].get("aspect_ratio"), "reference": rs[0].get("reference")}
        seeds = [r["overrides"].get("fill.seed") for r in rs]
        of_seeds = len(rs) >= 2 and len(set(map(str, seeds))) == len(rs)  # the seeds of one point
        for v, e in VALUE_COLUMNS:
            if of_seeds:  # mean +- standard error over the seeds (transient.ensemble_value), N stated
                ev = ensemble_value([r.get(v) for r in rs])
                m, err = ev.mean, ev.se
                if ev.n == 1:  # one seed with a value: its own error
                    err = next((r.get(e) for r in rs if r.get(v) is not None), None)
                a[f"{v}_n"] = ev.n
            else:
                m, err, n = _wmean([(r.get(v), r.get(e)) for r in rs])
                if n == 0:  # values without errors: their mean, the error the scatter / sqrt(n) (unknown for one)
                    vals = [float(r[v]) for r in rs if r.get(v) is not None]
                    m = sum(vals) / len(vals) if vals else None
                    err = math.sqrt(sum((x - m) ** 2 for x in vals) / (len(vals) - 1) / len(vals)) if len(vals) >= 2 else None
            a[v], a[e] = m, err
        a["n_seeds"] = len(rs)
        a["average"] = "mean +- standard error over seeds (ensemble_value)" if of_seeds else "inverse-variance weighted mean (one run or repeated seeds)"
        a["wall_s"] = sum((r.get("wall_s") or 0.0) for r in rs)
        out.append(a)
    return out


def _flat(rows: list[dict]) -> tuple[list[str], list[dict]]:
    okeys: list[str] = []
    for r in rows:
        for k in r.get("overrides", {}):
            if k not in okeys:
                okeys.append(k)
    flat = []
    for r in rows:
        f = {k: v for k, v in r.items() if k != "overrides"}
        for k in okeys:
            f[k] = r.get("overrides", {}).get(k)
        flat.append(f)
    cols: list[str] = []
    for f in flat:
        for k in f:
            if k not in cols:
                cols.append(k)
    keep = {"run", "scene", "status", *okeys}  # columns no run has a value for are left out
    cols = [c for c in cols if c in keep or any(f.get(c) not in (None, "") for f in flat)]
    return cols, [{c: f.get(c) for c in cols} for f in flat]


def _write_table(rows: list[dict], stem: Path, note: str) -> None:
    cols, flat = _flat(rows)
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for f in flat:
            w.writerow({k: "" if f.get(k) is None else (json.dumps(f[k]) if isinstance(f[k], (list, dict)) else f[k]) for k in cols})
    from .analysis import _clean

    stem.with_suffix(".json").write_text(json.dumps(_clean({"columns": cols, "units": UNITS, "note": note, "rows": flat}), indent=1, default=str))


def report(out_dir: str | Path, report_dir: str | Path | None = None) -> dict:
    """Gather every run folder under out_dir (those holding campaign_run.json, else summary.json)
    into report/: campaign_runs.csv/.json (one row per run), campaign.csv/.json (averaged over
    seeds) and the figures. Needs nothing but the run folders."""
    out = Path(out_dir)
    rep = Path(report_dir) if report_dir else out / "report"
    dirs = sorted(p.parent for p in out.glob(f"*/{RUN_INFO}")) or sorted(p.parent for p in out.glob("*/summary.json"))
    if not dirs:
        raise CampaignError(out, [f"no run folders (*/{RUN_INFO} or */summary.json) in {out}"])
    rows = [run_row(d) for d in dirs]
    rep.mkdir(parents=True, exist_ok=True)
    _write_table(rows, rep / "campaign_runs", "one row per run folder; *_err is the run's own error (results.json: the autocorrelation-time error for the torque, S, D, theta_av)")
    agg = aggregate(rows)
    _write_table(agg, rep / "campaign", "averaged over seeds: mean +- standard error over the seeds (*_n seeds with a value) "
                 "where the runs are distinct seeds of one point; else inverse-variance weighted mean, *_err the larger of the "
                 "internal error and the scatter / sqrt(n) (column average says which)")
    figs = plot_campaign(agg, rep)
    figs.update(plot_torque_transients(rows, out, rep))
    done = sum(r["status"] == "done" for r in rows)
    print(f"campaign report: {done} of {len(rows)} runs finished; tables and {len(figs)} figure(s) in {rep}")
    return {"rows": rows, "aggregated": agg, "figures": figs, "dir": str(rep)}


def plot_campaign(rows: list[dict], rep: Path) -> dict:
    """theta_av and S against L/d and against the inertial number I, with error bars:
    theta_vs_aspect.png, S_vs_aspect.png, theta_vs_I.png, S_vs_I.png. One series per layer that
    has values (the cells' report_layers: surface, bulk, band mean, ...) and per value of the
    overrides other than the x axis's (e.g. one per drive.omega), so that points of different rates are told apart."""
    import numpy as np

    from .plots import _fig

    def val(r, name):
        return np.nan if r.get(name) is None else float(r[name])

    files = {}
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
    marks = {layer: mk for cell in CELLS.values() for layer, mk in cell.report_layers.items()}
    for xname, xerr, xl in (("aspect_ratio", None, "L/d"), ("inertial_number", "inertial_number_err", "inertial number I")):
        def label_of(r):  # the override that sets the x axis (particles.aspect_ratio, a cell's inertial_number) is no label
            ov = {k: v for k, v in r.get("overrides", {}).items() if k.split(".")[-1] != xname}
            return ", ".join(f"{k.split('.')[-1]} {v}" for k, v in ov.items())

        labels = sorted({label_of(r) for r in rows})
        for y, yl in (("theta_av", r"$\theta_{av}$ (deg)"), ("S", "S")):
            fig, ax = _fig(6.0, 4.2)
            a = ax[0][0]
            drawn = 0
            for layer, mk in marks.items():
                vname = f"{layer}_theta_av_deg" if y == "theta_av" else f"{layer}_S"
                for li, lab in enumerate(labels):
                    rs = [r for r in rows if label_of(r) == lab and np.isfinite(val(r, xname)) and np.isfinite(val(r, vname))]
                    if not rs:
                        continue
                    x = np.array([val(r, xname) for r in rs])
                    xe = None if xerr is None else np.array([val(r, xerr) for r in rs])
                    a.errorbar(x, [val(r, vname) for r in rs], [val(r, f"{layer}_{y}_err") for r in rs], xe, fmt=mk,
                               color=colors[li % len(colors)], capsize=2, label=f"{layer}" + (f", {lab}" if lab else ""))
                    drawn += 1
            if not drawn:
                continue
            a.set_xlabel(xl)
            a.set_ylabel(yl)
            a.legend(fontsize=6)
            name = f"{y.split('_')[0]}_vs_{'aspect' if xname == 'aspect_ratio' else 'I'}"
            fig.savefig(rep / f"{name}.png", dpi=120)
            files[name] = str(rep / f"{name}.png")
    return files


def plot_torque_transients(rows: list[dict], out: Path, rep: Path) -> dict:
    """M~ = M/M_inf against strain of every run that subtracted a reference, with that reference's
    curve (one panel per reference run): torque_transients.png."""
    import numpy as np

    from .plots import _arr, _fig

    groups: dict[str, list[tuple[str, dict]]] = {}
    for r in rows:
        rj = out / r["run"] / "results.json"
        if not rj.is_file():
            continue
        cv = (json.loads(rj.read_text()).get("torque") or {}).get("curve") or {}
        if cv.get("reference_M_tilde") and cv.get("strain"):
            groups.setdefault(r.get("reference") or "reference", []).append((r["run"], cv))
    if not groups:
        return {}
    fig, ax = _fig(6.4, 3.2 * len(groups), len(groups), 1)
    for a, (ref, items) in zip(ax[:, 0], groups.items()):
        g0, m0 = _arr(items[0][1]["strain"]), _arr(items[0][1]["reference_M_tilde"])
        a.plot(g0, m0, "k--", lw=1.5, label=f"reference {ref}")
        for rid, cv in items:
            a.plot(_arr(cv["strain"]), _arr(cv["M_tilde"]), "-", lw=1, label=rid)
        a.axhline(1, color="grey", lw=0.5)
        a.set_xlabel("strain")
        a.set_ylabel(r"$\widetilde M = M/M_\infty$")
        a.legend(fontsize=6)
        if np.isfinite(m0).any():
            a.set_xlim(0, np.nanmax(g0))
    fig.savefig(rep / "torque_transients.png", dpi=120)
    return {"torque_transients": str(rep / "torque_transients.png")}


# ------------------------------------------------------------------------------- the command


def main_campaign(path: str | None, *, report_dir: str | None = None, out: str | None = None, scheduler: str | None = None,
                  workers: int | None = None, device: str | None = None, max_steps: int | None = None, rerun: bool = False,
                  progress: bool = True, validate_only: bool = False, client=None) -> int:
    """`splitcell campaign`: 0 when every run finished, 1 when one failed or stopped, 2 on a bad file."""
    if report_dir is not None and path is None:
        report(report_dir)
        return 0
    p = plan(path, out=out, device=device)
    if validate_only:
        print(f"{path}: valid campaign '{p.campaign.name}': {len(p.runs)} runs into {p.out}")
        for r in p.runs:
            print(f"  {r.id}" + (f"  (reference: {r.reference})" if r.reference else ""))
        return 0
    t0 = time.perf_counter()
    results = execute(p, client=client, scheduler=scheduler, workers=workers, max_steps=max_steps, rerun=rerun, progress=progress)
    bad = {k: v for k, v in results.items() if v["status"] in ("failed", "stopped")}
    report(p.out)
    print(f"campaign {p.campaign.name}: {sum(v['status'] == 'done' for v in results.values())} run(s) finished now, "
          f"{sum(v['status'] == 'skipped' for v in results.values())} earlier, {len(bad)} failed or stopped; "
          f"{time.perf_counter() - t0:.0f} s")
    for k, v in bad.items():
        print(f"  {v['status']}: {k}: {v.get('error')}", file=sys.stderr)
    return 1 if bad else 0
