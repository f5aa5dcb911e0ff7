"""One tap: the half-sine pulse, then integration until mechanical equilibrium.

Also the deposition that makes the initial state: disks dropped from a dilute
random configuration, all in the air, and left to settle.
"""

import math
from dataclasses import dataclass

import numpy as np

from acquisition import sigint_deferred

from . import _bundles
from ._forces import ALL_WALLS, FLOOR, LEFT, RIGHT
from ._verlet import NOT_FINITE, OVERFLOW, OVERLAP, RUNNING, SETTLED, advance
from .state import State

__all__ = ["ALL_WALLS", "BlowUpError", "FLOOR", "LEFT", "RIGHT", "RUNNING", "SETTLED",
           "TapResult", "deposit", "initial_state", "integrate", "run_tap", "warm_up"]

# Steps per call into the compiled loop: long enough that the Python call is
# free, short enough for a live progress display (0.5 sqrt(d/g) at dt = 1e-4).
CHUNK_STEPS = 5000


class BlowUpError(RuntimeError):
    """The integration broke down (a non-finite value or an impossible overlap)."""


@dataclass(frozen=True)
class TapResult:
    """How a tap (or the deposition) ended.

    Attributes
    ----------
    settled : bool
        Mechanical equilibrium was reached before the cap.
    steps : int
        Time steps the tap took.
    settle_time : float
        Time from the end of the pulse to equilibrium (or to the cap),
        [sqrt(d/g)].
    """

    settled: bool
    steps: int
    settle_time: float


def integrate(state, cfg, amp, nu, max_steps, hold_steps, gravity=(0.0, -1.0),
              walls=ALL_WALLS, on_chunk=None, label="deposition"):
    """Advance ``state`` in chunks until equilibrium or ``max_steps``.

    Parameters
    ----------
    state : State
        Updated in place.
    cfg : SimConfig
        Contact law, time step and equilibrium tolerances.
    amp, nu : float
        Pulse amplitude [d] and frequency [sqrt(g/d)]; ``amp = 0`` for none.
    max_steps : int
        Cap on the steps.
    hold_steps : int
        Steps the contact network must hold for equilibrium; negative to run
        all ``max_steps``.
    gravity : (float, float)
        Gravity vector, [g].
    walls : int
        Bit mask of the walls present: `FLOOR`, `LEFT`, `RIGHT` or'ed (`ALL_WALLS`).
    on_chunk : callable, optional
        Called with the steps done so far after every chunk.
    label : str
        Names the tap in a blow-up message.

    Returns
    -------
    status : int
        The kernel's final status, `SETTLED` or `RUNNING`.
    steps : int
        Steps done.
    """
    e, i = cfg.equilibrium, cfg.integration
    p, c = state.particles(), state.contacts()
    law = _bundles.law(cfg.material)
    box = _bundles.box(cfg.system.width, walls, gravity, amp, nu)
    step = _bundles.stepping(i, e, hold_steps, sort=bool(state.cell_order))
    done = 0
    status = RUNNING
    while done < max_steps:
        status, steps, bad = advance(p, c, law, box, step, state.clock,
                                     min(CHUNK_STEPS, max_steps - done))
        done += steps
        if status in (NOT_FINITE, OVERLAP, OVERFLOW):
            what = {NOT_FINITE: "a non-finite position",
                    OVERLAP: f"an overlap above {i.max_overlap:g} d",
                    OVERFLOW: "a neighbour-list overflow"}[status]
            # The disk by its number at creation: the state may have renumbered it.
            who = f", particle {int(state.tag[bad])}" if bad >= 0 else ""
            raise BlowUpError(f"{label}, step {int(state.clock[0])}{who}: {what}; "
                              f"reduce dt or check the parameters")
        if on_chunk is not None:
            on_chunk(done)
        if status == SETTLED:
            break
    return status, done


def _hold_steps(cfg):
    # The holding time of the equilibrium criterion in whole steps.
    return int(math.ceil(cfg.equilibrium.hold_time / cfg.integration.dt))


def run_tap(state, cfg, gamma, nu, on_chunk=None, label="tap"):
    """Apply one half-sine tap of peak acceleration ``gamma`` [g] and frequency ``nu``
    [sqrt(g/d)], then integrate until mechanical equilibrium or the cap.

    Returns
    -------
    TapResult
    """
    dt = cfg.integration.dt
    amp = gamma / (2.0 * math.pi * nu) ** 2
    t_pulse = 0.5 / nu if amp > 0 else 0.0
    state.clock[0] = 0
    hold = _hold_steps(cfg)
    max_steps = int(math.ceil((t_pulse + cfg.equilibrium.max_settle_time) / dt))
    status, steps = integrate(state, cfg, amp, nu, max_steps, hold, on_chunk=on_chunk, label=label)
    return TapResult(settled=status == SETTLED, steps=steps,
                     settle_time=max(steps * dt - t_pulse, 0.0))


def initial_state(cfg):
    """The deposit's starting state: disks on a jittered dilute grid, all in the air.

    Diameters (with `System.polydispersity`), slots and velocities come from
    ``numpy.random.default_rng(cfg.seed)``, so a seed names one starting
    state for every engine. The state renumbers its disks in cell order at
    neighbour-list rebuilds (`State.tag` keeps their numbers here, in the
    order of the draws).

    Returns
    -------
    State
    """
    rng = np.random.default_rng(cfg.seed)
    s, dep = cfg.system, cfg.deposition
    n = s.n_particles
    d = s.diameter * (1.0 + s.polydispersity * rng.uniform(-1.0, 1.0, n))
    d_max = s.diameter * (1.0 + s.polydispersity)
    cols = int((s.width - d_max) / dep.spacing) + 1
    rows = -(-n // cols)
    # Leave one spare row so the choice of slots is random everywhere.
    slots = rng.choice((rows + 1) * cols, size=n, replace=False)
    slots.sort()
    row, col = np.divmod(slots, cols)
    x0 = 0.5 * (s.width - (cols - 1) * dep.spacing)
    jitter = 0.5 * (dep.spacing - d_max) * 0.9
    x = np.clip(x0 + col * dep.spacing + rng.uniform(-jitter, jitter, n),
                0.5 * d_max, s.width - 0.5 * d_max)
    y = 0.5 * d_max + 1.0 + row * dep.spacing + rng.uniform(-jitter, jitter, n)
    speed = dep.max_speed * np.sqrt(rng.uniform(0.0, 1.0, n))
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    mass = (d / s.diameter) ** 2
    return State.new(x, y, d, mass, s.width, cfg.integration.skin, cfg.integration.max_overlap,
                     vx=speed * np.cos(angle), vy=speed * np.sin(angle), cell_order=True)


def deposit(cfg, on_chunk=None):
    """The initial state (`initial_state`) dropped to rest.

    Returns
    -------
    state : State
    result : TapResult
        How the deposition ended (``settle_time`` is its whole duration).
    """
    state = initial_state(cfg)
    # Free fall from the top row plus the time to come to rest.
    fall = math.sqrt(2.0 * state.y.max()) + cfg.equilibrium.max_settle_time
    dt = cfg.integration.dt
    hold = _hold_steps(cfg)
    status, steps = integrate(state, cfg, 0.0, 1.0, int(math.ceil(fall / dt)), hold,
                              on_chunk=on_chunk, label="deposition")
    return state, TapResult(settled=status == SETTLED, steps=steps, settle_time=steps * dt)


def warm_up():
    """Compile (or load from the cache) every kernel of a run, on a scene of 8 disks.

    A driver calls this before it starts worker processes: numba's cache is not
    safe against several processes compiling the same function into it at once
    (numba issue 4807, a crash of the worker), while loading a finished cache is.
    A Ctrl-C during the loading is held until it ends (`sigint_deferred`).
    """
    from .config import SimConfig, System
    from .measure import measure
    cfg = SimConfig(system=System(n_particles=8, width=4.0)).replace(
        equilibrium={"max_settle_time": 0.2})
    with sigint_deferred():
        state, _ = deposit(cfg)
        run_tap(state, cfg, 2.0, 1.0)
        measure(state, cfg)
