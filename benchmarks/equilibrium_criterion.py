"""The equilibrium criterion measured: what still moves at the settle cap, and what phi the
criterion picks.

    python benchmarks/equilibrium_criterion.py capped [--tangential paper] [--probe 1.0]
    python benchmarks/equilibrium_criterion.py bias OUT.csv --config sim.toml
    python benchmarks/equilibrium_criterion.py bias-table OUT.csv
    python benchmarks/equilibrium_criterion.py run OUT --config sim.toml --rule ke
    python benchmarks/equilibrium_criterion.py table RUN [RUN ...] [--skip 10]

``capped`` reproduces the tap of ``benchmarks/dem_throughput.py`` ("one tap, Gamma 4.9,
nu 0.5" from its settled 512-disk bed), which runs into the 200 sqrt(d/g) cap, and
traces it: every ``--sample`` steps after the pulse it evaluates three criteria on the
same trajectory and prints when each would have ended the tap, with phi and Tr Sigma
there:

- ``plain``: tapbed's rule before the rattler rule, ``rattler_contacts = 0`` (the
  contact network unchanged for ``hold_time``, from the kernel's own per-step counter,
  and every disk slower than ``speed_tol``);
- ``tight``: the plain rule with ``--tight-hold`` and ``--tight-tol`` (1 sqrt(d/g) and
  1e-4 sqrt(g d), the tightened setting of issue 16's measurement);
- ``ke``: LAMMPS-style, the kinetic energy per disk (translation and rotation) below
  ``--ke-tol`` (1e-8 m g d);
- ``caged``: the plain rule with rattlers left out: disks with fewer than
  ``--min-contacts`` contacts (walls count) are ignored, both their speed and their
  contacts (that network is compared between samples, so a flicker shorter than a
  sample is missed), as long as they are at most ``--max-rattlers`` of the bed (a bed
  in flight is all rattlers) and none is faster than ``--rattler-speed`` (a disk
  still falling onto the bed has no contact either; a rattler rolling in its cage, with
  nothing to slow it down but a collision, is slower);
- ``rattler``: the plain rule's contact-network hold (every contact, the kernel's
  counter) with the rattlers left out of the speed test only, as long as they are slower
  than ``--rattler-speed``: the kernel change the ``caged`` measurements suggested, now
  tapbed's default (`sim.config.Equilibrium`).

At the cap it prints the disks still faster than ``speed_tol`` (speed, contacts,
height, whether anything lies above them), how the bed as a whole moves (centre of
mass, median speed), then integrates ``--probe`` sqrt(d/g) more one step at a time and
prints every contact that opens or closes.

``bias`` taps a bed and traces every tap until every criterion has held (or the
cap), and writes ``bias.csv``: per tap and criterion the time it held and phi, Tr Sigma
and z there, so that the criteria are compared on the same trajectories; the next tap
starts from where the last one ended.

``run`` taps a bed as ``tapbed simulate`` does but ends each tap by a prototype
criterion (``ke`` or ``caged``), and writes ``taps.csv`` (tapbed's columns) and
``run.json``, resumable per tap. ``table`` summarises run folders (``tapbed simulate``,
``run`` or ``benchmarks/lammps_peer.py``, whose rule is shown as ``LAMMPS``, hold 0 and
the rms speed of its KE threshold as tol): phi and Tr Sigma after ``--skip`` taps
(mean and standard error of the mean, taps taken as independent), settle time, capped
taps, steps and seconds per tap.

This is a measurement tool: the criteria here are copies of the logic for measuring
them, not the simulator's; tapbed's own criterion is in ``sim/_verlet.py``.
"""

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from acquisition import TAPS_COLUMNS, atomic_write, package_version  # noqa: E402
from sim import SimConfig, State, deposit, load_config, measure, run_tap  # noqa: E402
from sim.config import as_recorded  # noqa: E402
from sim.tap import integrate  # noqa: E402

RULES = ("plain", "tight", "ke", "caged", "rattler")
EXTRA = ("steps",)


def contact_keys(state):
    """Every contact of ``state`` as one integer per contact, sorted, by creation tag.

    A disk-disk contact of disks ``a < b`` (their numbers at creation) is
    ``a * (N + 3) + b``; a contact of disk ``a`` with the floor, left or right
    wall is ``a * (N + 3) + N + k`` (k = 0, 1, 2). Two states have the same
    contact network exactly when their keys are equal, whatever the state's
    internal numbering.
    """
    n, cap = state.nb_j.shape
    valid = np.arange(cap)[None, :] < state.nb_n[:, None]
    rows, slots = np.nonzero(valid & (state.nb_touch != 0))
    a, b = state.tag[rows], state.tag[state.nb_j[rows, slots]]
    wi, wk = np.nonzero(state.wall_touch != 0)
    lo = np.concatenate([np.minimum(a, b), state.tag[wi]]).astype(np.int64)
    hi = np.concatenate([np.maximum(a, b), n + wk]).astype(np.int64)
    return np.sort(lo * (n + 3) + hi)


def decode(keys, n):
    """``(a, b)`` of each key of `contact_keys`; ``b >= n`` is wall ``b - n``."""
    return keys // (n + 3), keys % (n + 3)


def contact_counts(keys, n):
    """Contacts of each disk (by creation tag), walls included, from `contact_keys`."""
    a, b = decode(keys, n)
    return np.bincount(a, minlength=n) + np.bincount(b[b < n], minlength=n)


def caged_keys(keys, counts, n, min_contacts):
    """The keys whose disks all have at least ``min_contacts`` contacts (rattlers out)."""
    a, b = decode(keys, n)
    ok = counts[a] >= min_contacts
    ok &= np.where(b < n, counts[np.minimum(b, n - 1)] >= min_contacts, True)
    return keys[ok]


def kinetic_per_disk(state):
    """Kinetic energy per disk, translation and rotation (I = m d^2 / 8), [m g d]."""
    ke = 0.5 * np.sum(state.mass * (state.vx ** 2 + state.vy ** 2))
    ke += 0.5 * np.sum(state.mass * state.d ** 2 / 8.0 * state.w ** 2)
    return float(ke / state.n)


def covered(x, y, d):
    """Whether each disk has another disk above it, overlapping it horizontally."""
    dx = np.abs(x[:, None] - x[None, :])
    reach = 0.5 * (d[:, None] + d[None, :])
    return np.any((dx < reach) & (y[None, :] > y[:, None]), axis=1)


def copy_state(state):
    """An independent copy of ``state`` (every persistent array copied)."""
    return State({name: np.array(value, copy=True) for name, value in state.arrays().items()})


class Tracker:
    """The three criteria evaluated on one tap's trajectory, sample by sample.

    State is real here (each criterion remembers since when it has held), so a
    small class. ``fired[rule]`` is ``(time after the pulse, measure dict)`` of
    the first sample where the rule held, or absent.
    """

    def __init__(self, cfg, t_pulse, ke_tol, min_contacts, max_rattlers, rattler_speed,
                 tight=(1.0, 1e-4)):
        self.cfg, self.t_pulse = cfg, t_pulse
        self.tight_hold, self.tight_tol = tight
        self.ke_tol, self.min_contacts, self.max_rattlers = ke_tol, min_contacts, max_rattlers
        self.rattler_speed = rattler_speed
        self.hold = cfg.equilibrium.hold_time
        self.tol = cfg.equilibrium.speed_tol
        self.caged_prev = None
        self.caged_since = None
        self.fired = {}
        self.last_keys = None
        self.changed_samples = 0

    def sample(self, state, t):
        """Evaluate every rule at time ``t`` [sqrt(d/g)] into the tap; returns the dict of
        this sample's figures."""
        n = state.n
        keys = contact_keys(state)
        counts_tag = contact_counts(keys, n)
        counts = counts_tag[state.tag]  # per disk in the state's order
        speed = np.hypot(state.vx, state.vy)
        ke = kinetic_per_disk(state)
        caged = caged_keys(keys, counts_tag, n, self.min_contacts)
        if self.caged_prev is None or not np.array_equal(caged, self.caged_prev):
            self.caged_since = t
        self.caged_prev = caged
        if self.last_keys is not None and not np.array_equal(keys, self.last_keys):
            self.changed_samples += 1
        self.last_keys = keys
        inside = counts >= self.min_contacts
        held = state.clock[1] * self.cfg.integration.dt
        after = t > self.t_pulse
        holds = {
            "plain": after and held >= self.hold and speed.max() < self.tol,
            "tight": after and held >= self.tight_hold and speed.max() < self.tight_tol,
            "ke": after and ke < self.ke_tol,
            "rattler": (after and held >= self.hold and speed[inside].max(initial=0.0) < self.tol
                        and speed.max() < self.rattler_speed),
            "caged": (after and t - self.caged_since >= self.hold
                      and np.mean(~inside) <= self.max_rattlers
                      and speed[inside].max() < self.tol
                      and speed.max() < self.rattler_speed),
        }
        for rule, ok in holds.items():
            if ok and rule not in self.fired:
                self.fired[rule] = (t - self.t_pulse, measure(state, self.cfg))
        return {"t": t - self.t_pulse, "ke": ke, "max_speed": float(speed.max()),
                "fast": int(np.sum(speed >= self.tol)),
                "fast_rattlers": int(np.sum((speed >= self.tol) & ~inside)),
                "rattlers": int(np.sum(~inside)),
                "max_caged_speed": float(speed[inside].max()) if inside.any() else 0.0,
                "held": held, "caged_held": t - self.caged_since}


def trace_tap(state, cfg, gamma, nu, sample_steps=100, stop_rule=None, ke_tol=1e-8,
              min_contacts=2, max_rattlers=0.1, rattler_speed=1e-2, tight=(1.0, 1e-4),
              on_sample=None):
    """One tap of ``state`` (in place), the trajectory of `sim.run_tap`, sampled.

    Integration runs in calls of ``sample_steps`` with the equilibrium check
    off; splitting the run into calls does not change it (`sim._verlet.advance`),
    so this is the trajectory `sim.run_tap` follows until it would stop.

    Parameters
    ----------
    stop_rule : str, optional
        End the tap when this rule (`RULES`) first holds, ``"all"`` when every rule
        has; None runs to the cap.
    on_sample : callable, optional
        Called with each sample's dict.

    Returns
    -------
    tracker : Tracker
        With ``fired`` filled in.
    steps : int
        Steps done.
    """
    dt = cfg.integration.dt
    amp = gamma / (2.0 * math.pi * nu) ** 2
    t_pulse = 0.5 / nu if amp > 0 else 0.0
    max_steps = int(math.ceil((t_pulse + cfg.equilibrium.max_settle_time) / dt))
    state.clock[0] = 0
    tracker = Tracker(cfg, t_pulse, ke_tol, min_contacts, max_rattlers, rattler_speed, tight)
    done = 0
    while done < max_steps:
        _, steps = integrate(state, cfg, amp, nu, min(sample_steps, max_steps - done), -1)
        done += steps
        figures = tracker.sample(state, done * dt)
        if on_sample is not None:
            on_sample(figures)
        if stop_rule in tracker.fired or (stop_rule == "all"
                                          and len(tracker.fired) == len(RULES)):
            break
    return tracker, done


def probe_events(state, cfg, duration):
    """Integrate ``duration`` [sqrt(d/g)] one step at a time (box at rest); every contact
    that opens or closes as ``(time, key, opened)``."""
    dt = cfg.integration.dt
    events = []
    keys = contact_keys(state)
    for k in range(int(round(duration / dt))):
        integrate(state, cfg, 0.0, 1.0, 1, -1)
        now = contact_keys(state)
        if not np.array_equal(now, keys):
            for key in np.setdiff1d(keys, now):
                events.append(((k + 1) * dt, int(key), True))
            for key in np.setdiff1d(now, keys):
                events.append(((k + 1) * dt, int(key), False))
            keys = now
    return events


def capped(args):
    if args.config:
        cfg = load_config(args.config)
        _, gammas, nus = cfg.protocol.schedule()
        gamma, nu = float(gammas[args.tap - 1]), float(nus[args.tap - 1])
        print(f"{args.config}: tap {args.tap} of seed {cfg.seed}, {cfg.system.n_particles} disks, "
              f"tangential law {cfg.material.tangential}")
        state, result = deposit(cfg)
        for k in range(args.tap - 1):
            if args.replay == "bias":
                trace_tap(state, cfg, float(gammas[k]), float(nus[k]), args.sample,
                          stop_rule="all", ke_tol=args.ke_tol, min_contacts=args.min_contacts,
                          max_rattlers=args.max_rattlers, rattler_speed=args.rattler_speed,
                          tight=(args.tight_hold, args.tight_tol))
            else:
                run_tap(state, cfg, float(gammas[k]), float(nus[k]))
    else:
        cfg = SimConfig().replace(material={"tangential": args.tangential})
        gamma, nu = args.gamma, args.nu
        print(f"tangential law {args.tangential}; 512 disks; the bed of "
              "benchmarks/dem_throughput.py")
        state, result = deposit(cfg)
        integrate(state, cfg, 0.0, 1.0, 20000, -1)
    print(f"deposit settled={result.settled} after {result.settle_time:.1f} sqrt(d/g); "
          f"tap Gamma {gamma}, nu {nu}, traced every {args.sample} steps", flush=True)
    print(f"{'t':>7} {'KE/N':>9} {'max v':>9} {'n>tol':>6} {'fast r':>6} {'rattl':>6} "
          f"{'caged v':>9} {'net held':>9} {'caged held':>10}")
    marks = iter(sorted(set(args.marks)))
    nxt = [next(marks, math.inf)]

    def show(s):
        if s["t"] >= nxt[0]:
            print(f"{s['t']:7.2f} {s['ke']:9.2e} {s['max_speed']:9.2e} {s['fast']:6d} "
                  f"{s['fast_rattlers']:6d} {s['rattlers']:6d} {s['max_caged_speed']:9.2e} "
                  f"{s['held']:9.3f} "
                  f"{s['caged_held']:10.3f}", flush=True)
            while nxt[0] <= s["t"]:
                nxt[0] = next(marks, math.inf)

    started = time.perf_counter()
    tracker, steps = trace_tap(state, cfg, gamma, nu, args.sample,
                               ke_tol=args.ke_tol, min_contacts=args.min_contacts,
                               max_rattlers=args.max_rattlers,
                               rattler_speed=args.rattler_speed,
                               tight=(args.tight_hold, args.tight_tol), on_sample=show)
    print(f"{steps} steps in {time.perf_counter() - started:.0f} s; samples where the "
          f"network had changed since the previous one: {tracker.changed_samples}")
    print(f"\n{'rule':<8} {'fires at':>9} {'phi':>8} {'Tr Sigma':>9} {'z':>6}")
    for rule in RULES:
        if rule in tracker.fired:
            t, m = tracker.fired[rule]
            print(f"{rule:<8} {t:9.2f} {m['phi']:8.4f} {m['Sigma_xx'] + m['Sigma_yy']:9.1f} "
                  f"{m['z']:6.3f}")
        else:
            print(f"{rule:<8} {'capped':>9}")
    m = measure(state, cfg)
    print(f"{'at cap':<8} {'':>9} {m['phi']:8.4f} {m['Sigma_xx'] + m['Sigma_yy']:9.1f} "
          f"{m['z']:6.3f}")

    n = state.n
    o = state.in_creation_order
    x, y, d = o(state.x), o(state.y), o(state.d)
    vx, vy, w = o(state.vx), o(state.vy), o(state.w)
    speed = np.hypot(vx, vy)
    counts = contact_counts(contact_keys(state), n)
    above = covered(x, y, d)
    tol = cfg.equilibrium.speed_tol
    fast = np.flatnonzero(speed >= tol)
    print(f"\nat the cap: {fast.size} disks at or above speed_tol {tol:g}; bed: median speed "
          f"{np.median(speed):.2e}, centre of mass v = ({np.mean(vx):+.2e}, {np.mean(vy):+.2e})"
          f", contacts per disk {np.bincount(counts)} (index = contacts)")
    print(f"{'disk':>5} {'speed':>9} {'vx':>10} {'vy':>10} {'omega':>10} {'contacts':>8} "
          f"{'y':>7} {'covered':>7}")
    for k in fast[np.argsort(-speed[fast])][:args.top]:
        print(f"{k:5d} {speed[k]:9.2e} {vx[k]:+10.2e} {vy[k]:+10.2e} {w[k]:+10.2e} "
              f"{counts[k]:8d} {y[k]:7.2f} {str(bool(above[k])):>7}")
    events = probe_events(state, cfg, args.probe)
    print(f"\ncontact changes over {args.probe:g} sqrt(d/g) more, step by step: {len(events)}")
    for t, key, opened in events[:args.top]:
        a, b = decode(np.int64(key), n)
        other = f"disk {b}" if b < n else ("floor", "left wall", "right wall")[b - n]
        print(f"  t+{t:.4f} disk {a} - {other} {'opened' if opened else 'closed'}"
              f" (contacts now {counts[a]}, speed {speed[a]:.1e})")
    if events:
        involved = {int(decode(np.int64(k), n)[0]) for _, k, _ in events}
        involved |= {int(b) for _, k, _ in events for b in [decode(np.int64(k), n)[1]] if b < n}
        print(f"disks involved: {sorted(involved)}")


def bias(args):
    cfg = load_config(args.config) if args.config else SimConfig()
    out = Path(args.out)
    state, result = deposit(cfg)
    segments, gammas, nus = cfg.protocol.schedule()
    print(f"seed {cfg.seed}, {cfg.system.n_particles} disks, {cfg.material.tangential} law, "
          f"cap {cfg.equilibrium.max_settle_time:g}; deposit settled={result.settled}", flush=True)
    rows = []
    for k in range(cfg.protocol.n_taps):
        tracker, steps = trace_tap(state, cfg, float(gammas[k]), float(nus[k]), args.sample,
                                   stop_rule="all", ke_tol=args.ke_tol,
                                   min_contacts=args.min_contacts, max_rattlers=args.max_rattlers,
                                   rattler_speed=args.rattler_speed,
                                   tight=(args.tight_hold, args.tight_tol))
        end = measure(state, cfg)
        row = {"tap": k + 1, "steps": steps, "phi_end": end["phi"],
               "TrSigma_end": end["Sigma_xx"] + end["Sigma_yy"]}
        for rule in RULES:
            t, m = tracker.fired.get(rule, (math.nan, None))
            row[f"t_{rule}"] = t
            row[f"phi_{rule}"] = m["phi"] if m else math.nan
            row[f"TrSigma_{rule}"] = m["Sigma_xx"] + m["Sigma_yy"] if m else math.nan
            row[f"z_{rule}"] = m["z"] if m else math.nan
        rows.append(row)
        atomic_write(out, pd.DataFrame(rows).to_csv(index=False, lineterminator="\n"))
        print(" ".join(f"{rule} {row[f't_{rule}']:6.2f} {row[f'phi_{rule}']:.4f}" for rule in RULES)
              + f" | end {row['phi_end']:.4f}", flush=True)
    bias_summary(pd.DataFrame(rows))


def bias_summary(frame):
    """Print, per criterion, how often it held before the cap and how far its phi and
    Tr Sigma are from where the tap ended and from the plain rule's, on the same taps."""
    print(f"{len(frame)} taps; the plain rule held before the cap in "
          f"{int(frame['phi_plain'].notna().sum())}")
    print("criterion: taps where it held before the cap; its phi and Tr Sigma minus those at "
          "the end of the tap (all criteria held, or the cap), mean and max |.|; median time")
    rules = [rule for rule in RULES if f"phi_{rule}" in frame]
    for rule in rules:
        held = frame[frame[f"phi_{rule}"].notna()]
        dphi = held[f"phi_{rule}"] - held["phi_end"]
        dtr = held[f"TrSigma_{rule}"] - held["TrSigma_end"]
        print(f"{rule:<8} {len(held):3d}/{len(frame)}  dphi {dphi.mean():+.5f} "
              f"(max {dphi.abs().max():.5f})  dTrSigma {dtr.mean():+.1f} "
              f"(max {dtr.abs().max():.1f})  t {held[f't_{rule}'].median():.2f}")
    print("on the taps where the plain rule held: minus the plain rule's")
    for rule in rules[1:]:
        both = frame[[f"phi_{rule}", "phi_plain"]].dropna()
        dphi = both[f"phi_{rule}"] - both["phi_plain"]
        dtr = (frame[f"TrSigma_{rule}"] - frame["TrSigma_plain"]).dropna()
        print(f"{rule:<8} {len(both):3d}/{len(frame)}  dphi {dphi.mean():+.5f} "
              f"(max {dphi.abs().max():.5f})  dTrSigma {dtr.mean():+.1f} "
              f"(max {dtr.abs().max():.1f})")


def _meta_path(out):
    return Path(out) / "run.json"


def run(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_config(args.config) if args.config else SimConfig()
    ckpt = out / "checkpoint.npz"
    extra = {"rule": args.rule, "ke_tol": args.ke_tol, "min_contacts": args.min_contacts,
             "max_rattlers": args.max_rattlers, "rattler_speed": args.rattler_speed,
             "tight": [args.tight_hold, args.tight_tol], "sample_steps": args.sample}
    meta = {"config": cfg.to_dict(), "seed": cfg.seed, "version": package_version(),
            "criterion": extra, "steps_total": 0, "wall_seconds": 0.0, "taps_done": 0,
            "n_taps": cfg.protocol.n_taps, "status": "running"}
    rows = []
    if ckpt.exists():
        state, saved = State.load(ckpt)
        old = json.loads(str(saved["meta"]))
        if old["config"] != json.loads(json.dumps(meta["config"])) or old["criterion"] != extra:
            sys.exit(f"{ckpt}: holds a run of another config or criterion; use another folder")
        meta.update({k: old[k] for k in ("steps_total", "wall_seconds")})
        rows = json.loads(str(saved["rows"]))
    else:
        state, result = deposit(cfg)
        meta["steps_total"] = result.steps
    segments, gammas, nus = cfg.protocol.schedule()
    started, wall_before = time.perf_counter(), meta["wall_seconds"]
    for k in range(len(rows), cfg.protocol.n_taps):
        tracker, steps = trace_tap(state, cfg, float(gammas[k]), float(nus[k]), args.sample,
                                   stop_rule=args.rule, ke_tol=args.ke_tol,
                                   min_contacts=args.min_contacts,
                                   max_rattlers=args.max_rattlers,
                                   rattler_speed=args.rattler_speed,
                                   tight=(args.tight_hold, args.tight_tol))
        settled = args.rule in tracker.fired
        settle_time = tracker.fired[args.rule][0] if settled else cfg.equilibrium.max_settle_time
        row = {"tap": k + 1, "segment": int(segments[k]), "gamma": float(gammas[k]),
               "nu": float(nus[k]), "settle_time": settle_time, "settled": settled,
               "steps": steps, **measure(state, cfg)}
        rows.append([row[c] for c in TAPS_COLUMNS + EXTRA])
        meta["steps_total"] += steps
        meta["taps_done"] = len(rows)
        meta["wall_seconds"] = wall_before + time.perf_counter() - started
        frame = pd.DataFrame(rows, columns=list(TAPS_COLUMNS + EXTRA))
        atomic_write(out / "taps.csv", frame.to_csv(index=False, lineterminator="\n"))
        state.save(ckpt, rows=json.dumps(rows), meta=json.dumps(meta))
        atomic_write(_meta_path(out), json.dumps(meta, indent=2) + "\n")
        print(f"tap {k + 1}: phi {row['phi']:.4f} settled={settled} {settle_time:.2f} "
              f"sqrt(d/g), {steps} steps", flush=True)
    meta["status"] = "finished"
    atomic_write(_meta_path(out), json.dumps(meta, indent=2) + "\n")


def summarise(folder, skip):
    """One row of the criterion table for the run in ``folder``."""
    folder = Path(folder)
    taps = pd.read_csv(folder / "taps.csv")
    meta = json.loads((folder / "run.json").read_text())
    late = taps[(taps["tap"] > skip) & taps["settled"].astype(bool)]
    tr = late["Sigma_xx"] + late["Sigma_yy"]
    n = len(late)
    sem = (lambda v: float(v.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan)
    eq = as_recorded(meta["config"])["equilibrium"]
    rule = "rattler" if eq.get("rattler_contacts", 0) > 0 else "plain"
    crit = meta.get("criterion", {}).get("rule", rule)
    if meta.get("engine") == "LAMMPS":
        crit = "LAMMPS"
        eq = {"hold_time": 0.0, "speed_tol": math.sqrt(2.0 * meta["lammps"]["ke_tol"])}
    steps = taps["steps"] if "steps" in taps else pd.Series(np.nan, index=taps.index)
    return {"run": folder.name, "rule": crit, "hold": eq["hold_time"], "tol": eq["speed_tol"],
            "taps": len(taps), "n": n, "phi": float(late["phi"].mean()), "phi_sem": sem(late["phi"]),
            "TrSigma": float(tr.mean()), "TrSigma_sem": sem(tr),
            "settle": float(taps["settle_time"].median()),
            "capped": int((~taps["settled"].astype(bool)).sum()),
            "steps_per_tap": float(steps.mean()),
            "s_per_tap": meta["wall_seconds"] / max(len(taps), 1)}


def table(args):
    print(f"phi, Tr Sigma: settled taps after tap {args.skip}, mean +- standard error "
          "(taps taken as independent); settle: median over all taps [sqrt(d/g)]")
    print(f"{'run':<22} {'rule':<8} {'hold':>5} {'tol':>7} {'taps':>4} {'phi':>16} "
          f"{'Tr Sigma':>14} {'settle':>7} {'capped':>6} {'steps/tap':>10} {'s/tap':>7}")
    for folder in args.runs:
        r = summarise(folder, args.skip)
        print(f"{r['run']:<22} {r['rule']:<8} {r['hold']:5g} {r['tol']:7.0e} {r['taps']:4d} "
              f"{r['phi']:8.4f}+-{r['phi_sem']:.4f} {r['TrSigma']:7.0f}+-{r['TrSigma_sem']:<5.0f} "
              f"{r['settle']:7.2f} {r['capped']:6d} {r['steps_per_tap']:10.3g} "
              f"{r['s_per_tap']:7.1f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--sample", type=int, default=100, help="steps between samples")
    common.add_argument("--ke-tol", type=float, default=1e-8, help="KE per disk [m g d]")
    common.add_argument("--min-contacts", type=int, default=2,
                        help="fewer contacts than this makes a rattler (caged rule)")
    common.add_argument("--max-rattlers", type=float, default=0.1,
                        help="largest share of rattlers the caged rule ignores")
    common.add_argument("--rattler-speed", type=float, default=1e-2,
                        help="a rattler faster than this [sqrt(g d)] blocks the caged rule")
    common.add_argument("--tight-hold", type=float, default=1.0, help="[sqrt(d/g)]")
    common.add_argument("--tight-tol", type=float, default=1e-4, help="[sqrt(g d)]")
    p = sub.add_parser("capped", parents=[common], help="trace the capped tap")
    p.add_argument("--tangential", default="paper", choices=("paper", "truncated"))
    p.add_argument("--config", help="trace a tap of this config's run instead (TOML)")
    p.add_argument("--tap", type=int, default=1, help="which tap of --config's run")
    p.add_argument("--replay", default="simulate", choices=("simulate", "bias"),
                   help="the taps before --tap as tapbed simulate runs them, or as bias does")
    p.add_argument("--gamma", type=float, default=4.9)
    p.add_argument("--nu", type=float, default=0.5)
    p.add_argument("--probe", type=float, default=1.0, help="step-by-step probe [sqrt(d/g)]")
    p.add_argument("--top", type=int, default=30, help="rows of the per-disk tables")
    p.add_argument("--marks", type=float, nargs="*",
                   default=[0, 1, 2, 5, 10, 20, 50, 100, 150, 199.9],
                   help="times after the pulse to print a sample at [sqrt(d/g)]")
    p.set_defaults(func=capped)
    p = sub.add_parser("run", parents=[common], help="a run ended by a prototype rule")
    p.add_argument("out")
    p.add_argument("--config", help="tapbed simulate config (TOML)")
    p.add_argument("--rule", default="ke", choices=RULES)
    p.set_defaults(func=run)
    p = sub.add_parser("bias", parents=[common], help="every criterion on the same taps")
    p.add_argument("out", help="CSV to write")
    p.add_argument("--config", help="tapbed simulate config (TOML)")
    p.set_defaults(func=bias)
    p = sub.add_parser("bias-table", help="summarise a bias CSV (also while it grows)")
    p.add_argument("csv")
    p.set_defaults(func=lambda args: bias_summary(pd.read_csv(args.csv)))
    p = sub.add_parser("table", help="the criterion table of run folders")
    p.add_argument("runs", nargs="+")
    p.add_argument("--skip", type=int, default=10, help="taps left out as the transient")
    p.set_defaults(func=table)
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
