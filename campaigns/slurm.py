"""Run a campaign on a SLURM cluster: each SLURM job is one Dask worker holding one GPU.

    pip install "splitcell[campaign]" dask-jobqueue
    python campaigns/slurm.py campaigns/paper.yaml --jobs 8

The scheduler runs in this process (on the login node, or in a small job of its own); the workers
are SLURM jobs that dask-jobqueue submits with sbatch. Each worker has one thread, so it runs one
splitcell run at a time on the GPU SLURM gave it (CUDA_VISIBLE_DEVICES: the scenes' `device:
auto` finds it as cuda:0). Runs write into the campaign's `out:` folder, which must be on a
file system the nodes share. A job that hits its walltime or is preempted is a lost worker: the
scheduler gives its run to another worker, which resumes from the checkpoint
(outputs.checkpoint_every), up to the campaign's `retries:` times. Killing this script stops the
campaign; starting it again skips the finished runs and resumes the others.

Edit the SLURMCluster arguments for your site (queue, account, GPUs, memory, walltime, modules).
"""

import argparse

import dask
from dask_jobqueue import SLURMCluster
from distributed import Client

from splitcell.campaign import CampaignError, cluster_config, load_campaign, main_campaign


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign")
    ap.add_argument("--jobs", type=int, default=4, help="SLURM jobs (= workers = GPUs) at most")
    ap.add_argument("--queue", default="gpu")
    ap.add_argument("--account", default=None)
    ap.add_argument("--walltime", default="04:00:00")
    args = ap.parse_args()
    try:
        camp, _ = load_campaign(args.campaign)
    except CampaignError as exc:
        print(exc)
        return 2
    with dask.config.set(cluster_config(camp.retries)):  # allowed-failures: read by the scheduler started here
        cluster = SLURMCluster(
            queue=args.queue,
            account=args.account,
            cores=1,  # one Dask thread per worker: one run at a time
            processes=1,
            job_cpu=8,  # CPU cores booked per job (host side of a run, HDF5, analysis)
            memory="32GB",
            walltime=args.walltime,
            job_extra_directives=["--gres=gpu:1"],
            job_script_prologue=["source .venv/bin/activate"],  # or `module load ...`
            log_directory="slurm-logs",
        )
        cluster.adapt(minimum_jobs=0, maximum_jobs=args.jobs)  # jobs come and go with the queued runs
        with Client(cluster) as client:
            print(cluster.job_script())
            try:
                return main_campaign(args.campaign, client=client)
            except CampaignError as exc:
                print(exc)
                return 2
            finally:
                cluster.close()


if __name__ == "__main__":
    raise SystemExit(main())
