"""``tapbed demo``: the main job on the bundled sample data.

1. process the bundled experiment's tap photos (``sample_data/experiment``);
2. run a short companion simulation live (deposit + a few taps of 512 disks
   at Gamma 4.9, nu 0.5 sqrt(g/d), the paper's setup);
3. write the experiment-vs-simulation report from the bundled simulation
   tables (``sample_data/simulation``; the live run, a few taps from a fresh
   deposit and so no steady state, is reported beside them, not pooled into
   them) and say where it is.

Everything goes under ``-o`` (default ``tapbed-demo``); running it again
resumes: processed photos and finished taps are kept.
"""

import os
import sys
import time
from pathlib import Path

from acquisition import InputError, Protocol
from sim import SimConfig, simulate
from tapbed._output import check_output_folder

__all__ = ["register", "run", "find_sample_data"]


def find_sample_data(explicit=None):
    """The ``sample_data`` folder: the one given, else ``./sample_data``, else the source tree's."""
    candidates = [Path(explicit)] if explicit else [
        Path.cwd() / "sample_data", Path(__file__).resolve().parents[2] / "sample_data"]
    for path in candidates:
        if (path / "experiment").is_dir():
            return path
    raise InputError(candidates[0], None, "no sample data here (expected a folder with "
                                          "experiment/ run folders); pass --data PATH or run "
                                          "from the tapbed source tree")


def register(sub):
    p = sub.add_parser("demo", help="process the sample experiment, run a companion "
                                    "simulation, write the report")
    p.add_argument("-o", "--out", type=Path, default=Path("tapbed-demo"),
                   help="output folder (default ./tapbed-demo)")
    p.add_argument("--data", type=Path, help="sample data folder (default ./sample_data)")
    p.add_argument("--taps", type=int, default=3, help="taps of the live simulation (default 3)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="processes for the photos (default: all cores)")
    p.set_defaults(func=run)


def run(args):
    check_output_folder(args.out)
    from compare import build_report
    from imaging import process_runs

    data = find_sample_data(args.data)
    out = args.out
    if args.taps < 1:
        raise InputError("--taps", None, f"expected an integer >= 1, got {args.taps}")
    runs = sorted(p for p in (data / "experiment").iterdir() if (p / "run.toml").is_file())
    if not runs:
        raise InputError(data / "experiment", None, "expected run folders with a run.toml")
    started = time.perf_counter()

    print(f"[1/3] processing {len(runs)} bundled experiment runs from {data / 'experiment'}")
    t = time.perf_counter()
    summary = process_runs(runs, out / "experiment", workers=args.workers, overlays=1)
    t_exp = time.perf_counter() - t
    if summary["internal"]:
        print(f"      {summary['internal']} photo(s) failed inside tapbed and are left out "
              "(see experiment/phi.csv); run the demo again to retry them", file=sys.stderr)

    print(f"[2/3] running the companion simulation now: deposit + {args.taps} taps of 512 "
          f"disks at Gamma 4.9, nu 0.5 sqrt(g/d) -> {out / 'simulation-live'}")
    cfg = SimConfig(protocol=Protocol.constant(4.9, 0.5, args.taps))
    t = time.perf_counter()
    live = simulate(cfg, out / "simulation-live", resume=True)
    t_sim = time.perf_counter() - t

    bundled = sorted(p for p in (data / "simulation").glob("*")
                     if (p / "sweep.csv").is_file() or (p / "taps.csv").is_file())
    # A few taps from a fresh deposit are no steady state: pooled with the
    # bundled runs at the same Gamma and nu they would pull that state's phi
    # toward the deposit's. The live run is reported beside the bundled
    # tables, not mixed into them; without bundled tables it is all the
    # report has.
    sim_dirs = bundled or [out / "simulation-live"]
    labels = {str(p): "bundled (sample_data)" for p in bundled}
    labels[str(out / "simulation-live")] = (f"computed now by tapbed demo "
                                            f"({t_sim:.0f} s on this machine)")
    labels[str(out / "experiment")] = (f"bundled synthetic photos, processed now "
                                       f"({t_exp:.0f} s)")
    done = (f"The companion simulation (deposit + {args.taps} taps of 512 disks at Gamma 4.9, "
            f"nu 0.5, in {out / 'simulation-live'}) was computed now, in {t_sim:.0f} s: phi = "
            f"{live['phi'].iloc[-1]:.4f} after its last tap")
    notes = [f"{done}. A fresh deposit after so few taps is not a steady state, so it is not "
             f"pooled with the bundled simulation tables (sample_data/simulation), from which "
             f"the steady states here come." if bundled else
             f"{done}; no bundled simulation tables were found, so the simulation states here "
             f"are this short run's alone (not a steady state).",
             f"The experiment is the bundled synthetic one (sample_data/experiment), its photos "
             f"processed now in {t_exp:.0f} s."]
    print(f"[3/3] writing the report from {len(sim_dirs)} simulation folder(s) and the experiment")
    report = build_report([out / "experiment"], sim_dirs, out / "report", notes=notes,
                          labels=labels, title="tapbed demo report")
    print(f"report: {report.index}  ({time.perf_counter() - started:.0f} s in all)")
    return 0
