"""``tapbed sweep``: a Gamma x nu x runs grid and/or protocols, on every core or a Dask cluster.

Rerunning the same command skips finished tasks and resumes the others from
their checkpoints; a config that only grows the sweep (more Gamma or nu values,
runs, measured taps, protocols) adds to it. See `sim.sweep` for the config and
the files.
"""

from pathlib import Path

from sim.sweep import run_sweep
from tapbed._output import check_output_folder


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


def run(args):
    check_output_folder(args.out)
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
