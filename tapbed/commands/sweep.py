"""``tapbed sweep``: a Gamma x nu x runs grid and/or protocols, on every core or a Dask cluster.

Rerunning the same command skips finished tasks and resumes the others from
their checkpoints; a config that only grows the sweep (more Gamma or nu values,
runs, measured taps, protocols) adds to it. See `sim.sweep` for the config and
the files. Before any work, the memory of the tasks that run at once on the
local pool is estimated, and a sweep that cannot fit is refused in one line.
"""

import os
from pathlib import Path

from sim import load_sweep
from sim.config import footprint
from sim.sweep import run_sweep
from tapbed._output import check_output_folder
from tapbed._resources import refuse_beyond_memory


def register(sub):
    p = sub.add_parser("sweep", help="run many simulations (grid and protocols) -> one folder "
                                     "per task, sweep.csv, sweep.json; resumes, or grows, the "
                                     "sweep in DIR")
    p.add_argument("config", type=Path, help="sweep TOML: [sweep] and [base] (DESIGN section 8)")
    p.add_argument("-o", "--out", type=Path, required=True, help="sweep folder")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="processes of the local pool "
                                                   "(default: the core count)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on this Dask distributed scheduler (tcp://host:8786); its "
                            "workers must see -o at the same path")
    p.add_argument("--device", choices=("cpu", "gpu"), default="cpu",
                   help="gpu: every task as a replica of the batched engine on one GPU (needs "
                        "the gpu extra; Warp's CPU device where there is no GPU)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def check_memory(config, workers):
    """Refuse a sweep whose ``workers`` largest tasks cannot be held in memory at once.

    Parameters
    ----------
    config : path-like
        The sweep TOML.
    workers : int
        Processes of the local pool; each holds one task's state.

    Raises
    ------
    acquisition.InputError
        Those tasks need more memory than is available.
    """
    sweep = load_sweep(config)
    sizes = sorted((footprint(t.config(sweep.base))[0] for t in sweep.tasks()), reverse=True)
    at_once = sizes[:max(workers, 0)]

    def fits(available):
        held = 0.0
        for k, size in enumerate(at_once):
            held += size
            if held > available:
                return f"at most {k} workers (--workers)" if k else "fewer disks per task"
        return f"{len(at_once)} workers"

    refuse_beyond_memory(sum(at_once), config, "base.system.n_particles",
                         f"{len(at_once)} tasks at once (one per worker)", fits)


def run(args):
    check_output_folder(args.out)
    if args.device == "cpu" and args.scheduler is None:
        check_memory(args.config, args.workers or os.cpu_count() or 1)
    summary = run_sweep(args.config, args.out, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.quiet, device=args.device)
    n_done, n_failed = len(summary.finished), len(summary.failed)
    print(f"{n_done + n_failed} tasks: {n_done} finished, {n_failed} failed "
          f"-> {summary.out_dir / 'sweep.csv'}")
    print(f"compute {summary.compute_seconds:.1f} s over all tasks, "
          f"wall {summary.elapsed_seconds:.1f} s over all sessions")
    if summary.failed:
        print("failed (run the same command again to retry them):")
        for name, error in summary.failed:
            print(f"  {name}: {error}")
        return 1
    return 0
