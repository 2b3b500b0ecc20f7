"""`splitcell campaign` on a LocalCluster of two CPU worker processes with the tiny scene.

One cluster serves every test (module fixture); runs are the tiny cell of tests/data/tiny.yaml cut
to a few hundred driven steps. What is checked is the bookkeeping of the campaign, not physics:
every combination runs into its own folder, a reference finishes before the samples that
subtract it start, a failing run is reported while the others finish, a second invocation starts
nothing that is done, the report is rebuilt from the run folders alone, a bad override is refused
before anything runs, and a run whose worker is killed is started again and resumes from its
checkpoint.
"""

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from splitcell.campaign import RUN_INFO, cluster_config, main_campaign  # noqa: E402
from splitcell.cli import main  # noqa: E402

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"
# cut the tiny scene short: 0.005 s of settling at most, 0.01 s driven (~650 steps), no VTK
SHORT = """  outputs.vtk.every: null
  fill.settle_max_time: 0.005
  run.duration.time: 0.01
  outputs.hdf5.series_every: 0.001
"""


@pytest.fixture(scope="module")
def client():
    import dask

    with dask.config.set(cluster_config(3)):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        cl = distributed.Client(cluster)
    yield cl
    cl.close()
    cluster.close()


def _events(run_dir: Path) -> list[dict]:
    p = run_dir / "campaign.log"
    return [json.loads(x) for x in p.read_text().splitlines()] if p.exists() else []


def test_bad_override_refused_before_anything_runs(tmp_path, capsys):
    """A misspelt key path and a value of the wrong type are both reported, with the campaign
    file's line and the runs they spoil; exit status 2 and no run folder is made."""
    camp = tmp_path / "bad.yaml"
    camp.write_text(f"""name: bad
scenes: [{TINY}]
set:
{SHORT}  particles.diamter: 0.004
grid:
  drive.omega: [4.0, fast]
seeds: [1, 2]
out: runs
""")
    assert main(["campaign", str(camp)]) == 2
    err = capsys.readouterr().err
    assert "2 problem(s) in 4 of 4 combinations; nothing was run" in err
    assert "line 8: set.particles.diamter = 0.004: particles.diamter: unknown key 'diamter'" in err
    assert "allowed keys here: shape, diameter" in err
    assert "line 10: grid.drive.omega = 'fast': drive.omega: got 'fast'" in err
    assert "tiny__drive.omega=fast__seed=1" in err
    assert not (tmp_path / "runs").exists()


def test_example_campaigns_are_valid_files():
    """The committed campaign files pass the schema (their combinations are validated by
    `splitcell campaign FILE --validate`, which builds every clump template set: too slow here)."""
    from splitcell.campaign import load_campaign

    files = sorted((Path(__file__).resolve().parents[1] / "campaigns").glob("*.yaml"))
    assert len(files) >= 2
    for f in files:
        camp, _ = load_campaign(f)
        assert camp.scenes and camp.out


def test_grid_runs_reference_first_then_skipped(client, tmp_path, capsys):
    """drive.omega x {reference, sample}: the reference (renamed tinyref, torque transient on) runs
    at each omega, the sample (another fill seed) subtracts the reference of its own omega and
    starts only after that one ended. A second invocation starts nothing; the report is rebuilt
    from the folders alone, identical."""
    camp = tmp_path / "grid.yaml"
    camp.write_text(f"""name: grid
scenes:
  - scene: {TINY}
    set: {{name: tinyref, measurements.torque_reference: null}}
  - scene: {TINY}
    set: {{fill.seed: 4}}
set:
{SHORT}  measurements.torque_transient: true
  measurements.torque_reference: ../tinyref
grid:
  drive.omega: [4.0, 6.0]
out: runs
""")
    out = tmp_path / "runs"
    assert main_campaign(str(camp), client=client, progress=False) == 0
    for om in ("4", "6"):
        ref, sam = out / f"tinyref__drive.omega={om}", out / f"tiny__drive.omega={om}"
        for d in (ref, sam):
            assert (d / "summary.json").exists() and (d / "results.json").exists()
        assert json.loads((sam / RUN_INFO).read_text())["reference"] == ref.name
        tq = json.loads((sam / "results.json").read_text())["torque"]
        assert Path(tq["curves"]["reference"]) == ref.resolve()
        ref_end = [e["time"] for e in _events(ref) if e["event"] == "end"][0]
        sam_start = [e["time"] for e in _events(sam) if e["event"] == "start"][0]
        assert sam_start >= ref_end
    rows = json.loads((out / "report" / "campaign.json").read_text())["rows"]
    assert len(rows) == 4
    assert all(r["M_inf_Nm"] is not None and r["M_inf_err"] is not None for r in rows)
    assert (out / "report" / "torque_transients.png").exists()
    starts = {d.name: len(_events(d)) for d in out.iterdir() if d.is_dir() and d.name != "report"}

    capsys.readouterr()
    assert main_campaign(str(camp), client=client, progress=False) == 0
    assert "4 finished (skipped), 0 to run" in capsys.readouterr().out
    assert {d.name: len(_events(d)) for d in out.iterdir() if d.is_dir() and d.name != "report"} == starts

    before = (out / "report" / "campaign.csv").read_text()
    for f in (out / "report").iterdir():
        f.unlink()
    assert main(["campaign", "--report", str(out)]) == 0
    assert (out / "report" / "campaign.csv").read_text() == before


def test_killed_worker_task_is_retried_from_its_checkpoint(client, tmp_path, capsys):
    """The worker running the task is killed (SIGKILL) once the run has written a checkpoint;
    the scheduler runs the task again (allowed-failures), the run resumes from that checkpoint
    and finishes. Beside it, tinybad's guard (max_speed 1e-9 m/s) stops that run at its first
    check: the failure is reported (exit status 1) and does not stop the other run."""
    camp = tmp_path / "kill.yaml"
    camp.write_text(f"""name: kill
scenes:
  - {TINY}
  - scene: {TINY}
    set: {{name: tinybad, run.guard.max_speed: 1.0e-9}}
set:
{SHORT.replace('run.duration.time: 0.01', 'run.duration.time: 0.05')}  outputs.checkpoint_every: 0.01
out: runs
""")
    d = tmp_path / "runs" / "tiny"
    codes = []
    th = threading.Thread(target=lambda: codes.append(main_campaign(str(camp), client=client, progress=False)))
    th.start()
    t0 = time.time()
    killed = False
    while time.time() - t0 < 120 and not killed:
        time.sleep(0.05)
        if (d / "checkpoint.npz").exists() and _events(d):
            busy = [w for w, ks in client.processing().items() if any(str(k).startswith("splitcell-run-tiny-") for k in ks)]
            if busy:
                pid = client.run(os.getpid, workers=busy)[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = True
    th.join(180)
    assert killed and codes == [1]
    err = capsys.readouterr().err
    assert "FAILED tinybad: " in err and "max_speed" in err
    ev = _events(d)
    starts = [e for e in ev if e["event"] == "start"]
    assert len(starts) == 2 and starts[0]["resume"] is False and starts[1]["resume"] is True
    assert [e["status"] for e in ev if e["event"] == "end"] == ["done"]
    assert (d / "summary.json").exists()


@pytest.mark.parametrize("command", ["campaign", "run"])
@pytest.mark.parametrize("value", ["0", "-3", "many"])
def test_max_steps_below_one_is_refused_alike(command, value, tmp_path, capsys):
    """`campaign --max-steps` refuses what `run --max-steps` refuses (argparse: exit 2, before any
    file is read), naming the option, the value and the allowed range."""
    with pytest.raises(SystemExit) as exc:
        main([command, str(tmp_path / "never_read.yaml"), "--max-steps", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --max-steps: got {value if value != 'many' else repr(value)}; allowed: a whole number of steps, 1 or more" in err


@pytest.mark.parametrize("value", ["0", "-2", "few"])
def test_workers_below_one_is_refused(value, tmp_path, capsys):
    """`campaign --workers 0` used to be taken as "the default" (and a negative count reached
    LocalCluster): it is refused like --max-steps (argparse: exit 2, before any file is read),
    naming the option, the value and the allowed range."""
    with pytest.raises(SystemExit) as exc:
        main(["campaign", str(tmp_path / "never_read.yaml"), "--workers", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --workers: got {value if value != 'few' else repr(value)}; allowed: a whole number of worker processes, 1 or more" in err
