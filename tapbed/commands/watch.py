"""``tapbed watch RUN -o DIR``: process a run folder's photos while the rig writes them.

The rig writes ``RUN/images/`` (and ``RUN/accel/``) tap after tap; watch
follows the folder with filesystem events (watchdog), or by polling every
``--interval`` seconds (``--poll``, or where events are not to be had, as on
many network shares). A photo is taken once it is complete: its tap's
accelerometer trace has arrived (a rig writes the photo first), or its size
and modification time have not changed for ``--settle`` seconds. Stacks and
videos (see `acquisition.resolve_frames`) are taken frame by frame the same
way, their file standing for each frame.

Output, in DIR (the batch of `imaging.process_runs`, as ``tapbed process``):

``DIR/phi.csv``, ``centroids/``, ``photos/``, ``process.json``
    The files ``tapbed process RUN -o DIR`` writes (the same; ``overlays/``
    holds the latest photo's overlay only); ``phi.csv`` is
    rewritten atomically after each new photo and holds, once the rig is
    done, the same bytes ``tapbed process`` writes for the folder (rows of
    the photos complete so far until then).
``DIR/watch.json``
    The state, rewritten atomically after each photo: ``state``
    (``"watching"``, ``"reached"``, ``"idle"``, ``"stopped"``), ``taps`` and
    ``ok`` (rows, usable rows), ``last_tap``, the steady state of phi over
    the usable taps (``transient`` taps dropped by MSER-5, ``steady_since_tap``,
    ``n_steady``, ``mean``, ``sem`` (correlated error), ``std``,
    ``tau_int``, ``drift`` (z-score of a trend; NaN, here null, below 30
    steady taps), ``reliable``), ``targets``, ``reached``, the tap rate
    ``taps_per_s`` (from the photos' modification times) and ``forecast``
    (steady taps still needed for each target and the time they take at
    that rate). JSON has no NaN: a missing number is null.
``DIR/watch.html``
    A page that reloads itself every few seconds: phi against tap with the
    transient and the steady mean, the forecast, and the overlay of the
    latest photo (``DIR/overlays/<run>/``, only the latest kept; ``overlay``
    in watch.json).

The console gets one line per tap: tap, Gamma (measured or commanded), phi
(with ``+- phi_err`` where the table has that column), the running steady
mean +- its correlated error, tau_int, the transient and the drift test.

``--target-taps N`` and ``--target-err E`` end watch with status 0 once the
steady part holds N taps, or its error is at most E, with no drift (|drift|
below 3 where it is known). ``--idle-exit S`` ends it after S seconds without
a new photo (status 0 without targets, 1 with targets not reached). Ctrl-C
stops it cleanly (status 130, watch.json says ``stopped``); started again it
resumes like ``tapbed process``: photos done are not done again.
"""

import html
import json
import math
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import acquisition
from acquisition import InputError
from tapbed._output import check_output_folder

__all__ = ["register", "run"]

DRIFT_LIMIT = 3.0
"""|drift| z-score above which the steady part is taken to still trend (3 sigma)."""


def register(sub):
    """Add the ``watch`` sub-command to ``sub`` (an argparse subparsers object)."""
    p = sub.add_parser(
        "watch", help="follow a run folder while the rig writes it: phi.csv, steady state, "
                      "forecast",
        description="Process each tap photo of a run folder as soon as it is complete, and "
                    "say whether the bed is steady and how many more taps the error needs.")
    p.add_argument("run_dir", metavar="RUN", help="the run folder the rig writes")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--target-taps", type=int, metavar="N",
                   help="exit 0 once the steady part holds N taps")
    p.add_argument("--target-err", type=float, metavar="E",
                   help="exit 0 once the steady mean's correlated error is at most E")
    p.add_argument("--settle", type=float, default=0.5, metavar="S",
                   help="a photo without a trace is complete once unchanged for S s "
                        "(default 0.5)")
    p.add_argument("--interval", type=float, default=0.25, metavar="S",
                   help="longest wait between looks at the folder, s (default 0.25)")
    p.add_argument("--poll", action="store_true",
                   help="poll only, no filesystem events (network shares)")
    p.add_argument("--idle-exit", type=float, metavar="S",
                   help="exit after S s without a new photo")
    p.add_argument("--quiet", action="store_true", help="no line per tap")
    p.set_defaults(func=run)


def _check_args(args):
    check_output_folder(args.output)
    for flag, value, positive in (("--target-taps", args.target_taps, True),
                                  ("--target-err", args.target_err, True),
                                  ("--settle", args.settle, False),
                                  ("--interval", args.interval, True),
                                  ("--idle-exit", args.idle_exit, False)):
        if value is not None and not (math.isfinite(value)
                                      and (value > 0 if positive else value >= 0)):
            raise InputError(flag, None, f"expected a number {'>' if positive else '>='} 0, "
                                         f"got {value}")


class _Wakeup:
    """Set by a filesystem event under the run folder; the loop also wakes on a timeout."""

    def __init__(self, folder, use_events):
        self.event = threading.Event()
        self.observer = None
        if not use_events:
            return
        try:
            from watchdog.events import FileSystemEventHandler
            from watchdog.observers import Observer

            wake = self.event

            class Handler(FileSystemEventHandler):
                def on_any_event(self, event):
                    wake.set()

            self.observer = Observer()
            self.observer.schedule(Handler(), str(folder), recursive=True)
            self.observer.start()
        except (ImportError, OSError):
            self.observer = None  # no events here: the timeout polls

    def wait(self, seconds):
        self.event.wait(seconds)
        self.event.clear()

    def close(self):
        if self.observer is not None:
            self.observer.stop()
            self.observer.join()


def _complete(run, seen, now, settle):
    """The taps whose photo is complete; ``seen`` keeps each photo's last stamp and since when."""
    ready = set()
    for tap, image in run.images.items():
        if tap in run.traces:
            ready.add(tap)
            continue
        try:
            st = image.stat()
        except OSError:
            continue
        stamp = (st.st_size, st.st_mtime_ns)
        last = seen.get(str(image))
        if last is None or last[0] != stamp:
            seen[str(image)] = (stamp, now)
        elif st.st_size > 0 and now - last[1] >= settle:
            ready.add(tap)
    return ready


def _finite(value):
    return None if value is None or not math.isfinite(value) else float(value)


def _state(table, args, rate):
    """The steady state of the table's usable phi and what is left to reach the targets."""
    import compare

    ok = table[table["status"] == "ok"]
    st = compare.steady_state(ok["phi"].to_numpy())
    since = int(ok["tap"].iloc[st.transient]) if st.n else None
    no_drift = not (math.isfinite(st.drift) and abs(st.drift) > DRIFT_LIMIT)
    forecast, reached = {}, []
    if args.target_taps is not None:
        forecast["taps"] = max(0, args.target_taps - st.n)
        reached.append(st.n >= args.target_taps)
    if args.target_err is not None:
        # sem = std sqrt(2 tau / n): the steady taps that give the target error.
        need = (math.ceil(2.0 * st.tau_int * st.std ** 2 / args.target_err ** 2)
                if st.n > 1 and math.isfinite(st.std) else None)
        forecast["err_taps"] = None if need is None else max(0, need - st.n)
        reached.append(st.n > 1 and math.isfinite(st.sem) and st.sem <= args.target_err)
    more = [v for v in forecast.values() if v is not None]
    forecast["seconds"] = (max(more) / rate if more and rate else None)
    return {
        "taps": len(table), "ok": len(ok),
        "last_tap": int(table["tap"].iloc[-1]) if len(table) else None,
        "transient": st.transient, "steady_since_tap": since, "n_steady": st.n,
        "mean": _finite(st.mean), "sem": _finite(st.sem), "std": _finite(st.std),
        "tau_int": _finite(st.tau_int), "drift": _finite(st.drift), "reliable": st.reliable,
        "targets": {"taps": args.target_taps, "err": args.target_err},
        "reached": bool(reached) and any(reached) and no_drift and st.n > 0,
        "taps_per_s": _finite(rate), "forecast": forecast,
    }


def _rate(run, taps):
    """Taps per second over the last 20 photos, from their modification times."""
    stamps = []
    for tap in sorted(taps)[-20:]:
        try:
            stamps.append(run.images[tap].stat().st_mtime)
        except (OSError, KeyError):
            pass
    if len(stamps) < 2 or max(stamps) <= min(stamps):
        return None
    return (len(stamps) - 1) / (max(stamps) - min(stamps))


def _fmt(value, spec):
    return "-" if value is None else format(value, spec)


def _line(row, state, has_err):
    phi = _fmt(_finite(row.phi), ".4f")
    if has_err:
        phi += f" +- {_fmt(_finite(row.phi_err), '.4f')}"
    if row.status != "ok":
        phi = f"error ({str(row.error)[:60]})"
    return (f"tap {row.tap:>6}  Gamma {row.gamma:6.2f} {row.gamma_source[:4]}  phi {phi}  "
            f"steady {_fmt(state['mean'], '.4f')} +- {_fmt(state['sem'], '.4f')}  "
            f"tau {_fmt(state['tau_int'], '.1f')}  since tap {_fmt(state['steady_since_tap'], 'd')}"
            f"  drift {_fmt(state['drift'], '+.1f')}")


def _forecast_text(state):
    parts = []
    if state["steady_since_tap"] is not None:
        parts.append(f"steady since tap {state['steady_since_tap']} ({state['n_steady']} taps "
                     f"kept, tau_int {_fmt(state['tau_int'], '.1f')})")
    fc, targets = state["forecast"], state["targets"]
    if targets["taps"] is not None:
        parts.append(f"{fc['taps']} more steady taps for {targets['taps']}")
    if targets["err"] is not None:
        parts.append(f"{_fmt(fc['err_taps'], 'd')} more steady taps for +-{targets['err']:g}")
    if fc.get("seconds") is not None:
        parts.append(f"about {fc['seconds'] / 60:.1f} min at "
                     f"{state['taps_per_s']:.2f} taps/s")
    if state["reached"]:
        parts.append("target reached")
    return "; ".join(parts)


def _json_text(value):
    return json.dumps(value, indent=2, allow_nan=False)


def _write_status(out, run_dir, state, status, table, overlay=None):
    out = Path(out)
    doc = {"state": status, "run": str(run_dir), "phi_csv": str(out / "phi.csv"),
           "overlay": None if overlay is None else overlay.relative_to(out).as_posix(),
           "updated": datetime.now(timezone.utc).isoformat(timespec="seconds"), **state}
    acquisition.atomic_write(out / "watch.json", _json_text(doc))
    acquisition.atomic_write(out / "watch.html", _page(doc, table))


def _page(doc, table):
    """A self-refreshing page: phi against tap (inline SVG), the forecast, the latest overlay."""
    ok = table[table["status"] == "ok"] if table is not None else None
    svg = ""
    if ok is not None and len(ok) > 1:
        w, h, pad = 640, 240, 30
        t0, t1 = float(ok.tap.min()), float(ok.tap.max())
        p0, p1 = float(ok.phi.min()), float(ok.phi.max())
        span_t, span_p = max(t1 - t0, 1.0), max(p1 - p0, 1e-6)

        def xy(t, p):
            return (pad + (t - t0) / span_t * (w - 2 * pad),
                    h - pad - (p - p0) / span_p * (h - 2 * pad))

        points = " ".join(f"{x:.1f},{y:.1f}" for x, y in (xy(t, p) for t, p in
                                                           zip(ok.tap, ok.phi)))
        parts = [f'<svg width="{w}" height="{h}" style="border:1px solid #ccc">']
        if doc["steady_since_tap"] is not None:
            x0, _ = xy(doc["steady_since_tap"], p0)
            parts.append(f'<rect x="{x0:.1f}" y="0" width="{w - pad - x0:.1f}" height="{h}" '
                         'fill="#eef"/>')
            if doc["mean"] is not None:
                _, ym = xy(t0, doc["mean"])
                parts.append(f'<line x1="{pad}" x2="{w - pad}" y1="{ym:.1f}" y2="{ym:.1f}" '
                             'stroke="orange"/>')
        parts.append(f'<polyline points="{points}" fill="none" stroke="steelblue"/>')
        parts.append(f'<text x="{pad}" y="{h - 8}" font-size="11">tap {t0:.0f} - {t1:.0f}; '
                     f'phi {p0:.4f} - {p1:.4f}</text></svg>')
        svg = "".join(parts)
    summary = (f"phi = {_fmt(doc['mean'], '.4f')} +- {_fmt(doc['sem'], '.4f')} over "
               f"{doc['n_steady']} steady taps of {doc['ok']} usable ({doc['taps']} photos)")
    return (f'<!doctype html><html><head><meta charset="utf-8">'
            f'<meta http-equiv="refresh" content="3"><title>tapbed watch</title></head>'
            f'<body style="font-family:sans-serif"><h2>tapbed watch: '
            f'{html.escape(doc["run"])}</h2><p>{html.escape(doc["state"])}, updated '
            f'{doc["updated"]}, last tap {doc["last_tap"]}</p><p>{html.escape(summary)}</p>'
            f'<p>{html.escape(_forecast_text(doc))}</p>{svg}'
            + (f'<p>latest photo:<br><img src="{html.escape(doc["overlay"])}" '
               f'style="max-height:480px"></p>' if doc["overlay"] else "") +
            '<p><a href="watch.json">watch.json</a> · <a href="phi.csv">phi.csv</a></p>'
            '</body></html>')


def _previous_table(out):
    """The phi.csv of an earlier watch or process in DIR, or None."""
    import pandas as pd

    try:
        table = pd.read_csv(Path(out) / "phi.csv")
        table["tap"] = table["tap"].astype(int)
        return table
    except (OSError, ValueError, KeyError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None


def run(args):
    """Run ``tapbed watch`` from parsed arguments; returns the exit status (see the docstring)."""
    _check_args(args)
    import imaging

    run_dir, out = Path(args.run_dir), Path(args.output)
    acquisition.load_run(run_dir)  # a bad folder or run.toml: an error now, not later
    out.mkdir(parents=True, exist_ok=True)
    table = _previous_table(out)
    known = set() if table is None else set(table["tap"])
    wake = _Wakeup(run_dir, use_events=not args.poll)
    seen, taken, state, rate, drawn = {}, set(), None, None, None
    if table is not None:
        # A watch.json left by a run that ended says so no longer.
        _write_status(out, run_dir, _state(table, args, rate), "watching", table)
    resumed = bool(known)
    last_new = time.monotonic()
    try:
        while True:
            now = time.monotonic()
            folder = acquisition.resolve_frames(acquisition.load_run(run_dir))
            ready = _complete(folder, seen, now, args.settle)
            if ready - taken:
                latest = max(ready - taken)
                taken |= ready
                summary = imaging.process_runs(
                    [run_dir], out, workers=1, progress=False, only={folder.name: taken},
                    overlay_taps={folder.name: {latest}}, command="tapbed watch",
                    report_problems=False)
                table = summary["table"]
                overlay = out / "overlays" / folder.name / f"{folder.images[latest].stem}.png"
                if overlay.is_file():
                    if drawn is not None and drawn != overlay:
                        drawn.unlink(missing_ok=True)  # the page shows the latest tap only
                    drawn = overlay
                rate = _rate(folder, taken)
                fresh = [tap for tap in table["tap"] if tap not in known]
                if not args.quiet and resumed:
                    resumed = False
                    print(f"tapbed watch: resumed, {len(known & taken)} taps already in "
                          f"{out / 'phi.csv'}")
                if not args.quiet:
                    has_err = "phi_err" in table.columns
                    for tap in fresh:
                        upto = table[table["tap"] <= tap]
                        row = upto.iloc[-1]
                        print(_line(row, _state(upto, args, rate), has_err), flush=True)
                known |= set(fresh)
                state = _state(table, args, rate)
                if not args.quiet:
                    print(f"  {_forecast_text(state)}", flush=True)
                last_new = now
                if state["reached"]:
                    _write_status(out, run_dir, state, "reached", table, drawn)
                    print(f"tapbed watch: target reached: {_forecast_text(state)}")
                    return 0
                _write_status(out, run_dir, state, "watching", table, drawn)
            elif args.idle_exit is not None and now - last_new >= args.idle_exit:
                if table is not None:
                    _write_status(out, run_dir, state or _state(table, args, rate), "idle",
                                  table, drawn)
                print(f"tapbed watch: no new photo for {args.idle_exit:g} s; "
                      f"{0 if table is None else len(table)} taps in {out / 'phi.csv'}")
                targeted = args.target_taps is not None or args.target_err is not None
                return 1 if targeted else 0
            wake.wait(args.interval)
    except KeyboardInterrupt:
        if table is not None:
            _write_status(out, run_dir, _state(table, args, rate), "stopped", table, drawn)
        raise
    finally:
        wake.close()
