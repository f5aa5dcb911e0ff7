"""The cross-check scenes: each in our DEM, in pymunk, and against a closed form.

Every scene returns a `SceneResult`. Tolerances are computed next to each
check from the parameters and the numerics. For our DEM's collisions the
theory is the spring-dashpot's closed form as the integrator's step map
samples it (`_theory.restitution` with ``dt``: damping at the lagging
half-step velocity, a first-order shift), and the band is where the contact
opens and closes within a step, ``(1 +- beta dt)`` at each end
(`_theory.restitution_band`, ``beta = gamma_n / 2 m_eff``).
"""

import math

import numpy as np
from scipy.optimize import minimize_scalar

from sim import SimConfig
from sim.config import Equilibrium, Integration, Material, System
from sim.tap import ALL_WALLS, FLOOR, LEFT, RIGHT
from sim.measure import contact_forces

from ._engines import (PYMUNK_SLOP, PYMUNK_WALL_TILT, add_disk, add_fixed_disk, dem_run, dem_state,
                       pymunk_contacts, pymunk_space)
from ._table import SceneResult, check
from ._theory import (bounce_with_gravity, janssen_floor_share, janssen_wall_push,
                      normal_force_variation, restitution)

__all__ = ["column", "drop", "incline", "oblique", "pile", "silo"]

NAN = math.nan
PYMUNK_DT = 1e-4
"""pymunk's time step in the dynamic scenes, [sqrt(d/g)] (the DEM's dt: same sampling)."""


def _pymunk_steps(space, duration, dt, every=None, bodies=()):
    steps = int(round(duration / dt))
    per = max(1, int(round(every / dt))) if every else 0
    rows = []
    for k in range(steps):
        if per and k % per == 0:
            rows.append([k * dt] + [v for b in bodies for v in (b.position.x, b.position.y)])
        space.step(dt)
    return np.array(rows)


def _apexes(y, floor_y=0.5):
    """Apex heights above contact, [d], of each flight after the first impact.

    Local maxima of the sampled height: a threshold at contact would miss
    pymunk's impacts, caught between samples.
    """
    inner = (y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])
    return [float(v - floor_y) for v in y[1:-1][inner]]


def _soft_bounces(material, h0, bounces, dt):
    # Apex heights [d] of the spring-dashpot with gravity in contact, through the step map.
    v, heights = math.sqrt(2.0 * h0), []
    for _ in range(bounces):
        v, _tc = bounce_with_gravity(material.k_n, material.gamma_n, 1.0, v, dt=dt)
        heights.append(0.5 * v ** 2)
    return heights


def drop(h0=10.0, bounces=2, dts=(1.0e-4, 1.0e-5)):
    """A disk dropped from ``h0`` [d] above contact onto the floor: bounce heights.

    tapbed's theory is the spring-dashpot with gravity acting during the
    contact (`bounce_with_gravity`), as the integrator's step map samples it
    at each ``dt``; at ``dt -> 0`` it is the continuous closed form (the
    figure's dashed line). pymunk's is ``h_k = e^{2k} h0`` with the
    gravity-free closed form ``e`` (an instantaneous impulse).
    """
    name = "1 drop"
    material = Material()
    e = restitution(material.k_n, material.gamma_n, 1.0)
    checks, traces = [], {}
    rigid = [h0 * e ** (2 * k) for k in range(1, bounces + 1)]
    duration = math.sqrt(2.0 * h0) * (1.0 + 2.0 * e * (1.0 + e + e ** 2)) + 0.05
    for dt in dts:
        cfg = SimConfig(system=System(n_particles=1, width=20.0),
                        integration=Integration(dt=dt), material=material)
        s = dem_state(cfg, [10.0], [0.5 + h0])
        t, _x, y, *_ = dem_run(s, cfg, duration, walls=FLOOR, sample=1e-3)
        traces[f"tapbed dt={dt:g}"] = (t, y[:, 0])
        apex = _apexes(y[:, 0])
        soft = _soft_bounces(material, h0, bounces, dt)
        beta_dt = 0.5 * material.gamma_n / 1.0 * dt  # m_eff = m on the floor
        for k in range(bounces):
            # Each collision's e is off the step map's e' by (1 +- beta dt) at each contact
            # end (`restitution_band`), and h_k ~ (e_1 ... e_k)^2.
            tol = (1.0 + beta_dt) ** (4 * (k + 1)) - 1.0
            checks.append(check(name, f"h{k + 1} [d], tapbed dt={dt:g} (soft, g in contact)",
                                apex[k] if k < len(apex) else NAN, NAN, soft[k], tol, "rel",
                                "e' of the step map; each contact end within +-beta dt"))
    traces["continuum"] = _soft_bounces(material, h0, bounces, 0.0)
    space, props, _ = pymunk_space(material, 20.0, walls=FLOOR)
    body = add_disk(space, props, 10.0, 0.5 + h0)
    rows = _pymunk_steps(space, duration, PYMUNK_DT, every=1e-3, bodies=[body])
    traces["pymunk"] = (rows[:, 0], rows[:, 2])
    apex = _apexes(rows[:, 2])
    for k in range(bounces):
        # The impact is caught up to one step late, at most v dt deep; the bounce then
        # starts that far below contact and each flight's energy is off by g v dt.
        tol = 2 * (k + 1) * math.sqrt(2.0 * h0) * PYMUNK_DT / rigid[k]
        checks.append(check(name, f"h{k + 1} [d], pymunk (rigid, e = closed form)",
                            NAN, apex[k] if k < len(apex) else NAN, rigid[k], tol, "rel",
                            "impact detected within one step: v dt per flight"))
    traces["theory"] = rigid
    return SceneResult(name, tuple(checks), traces)


def _incline_dem(theta, mu, tangential, t1, t2):
    cfg = SimConfig(system=System(n_particles=1, width=1000.0),
                    material=Material(mu=mu, tangential=tangential))
    g = (math.sin(theta), -math.cos(theta))
    # Start at the static overlap so that no normal bounce disturbs the start.
    s = dem_state(cfg, [20.0], [0.5 - math.cos(theta) / cfg.material.k_n])
    dem_run(s, cfg, t1, gravity=g, walls=FLOOR)
    v1 = s.vx[0]
    dem_run(s, cfg, t2 - t1, gravity=g, walls=FLOOR)
    return (s.vx[0] - v1) / (t2 - t1), s.vx[0] + 0.5 * s.w[0]


def _incline_pymunk(theta, mu, t1, t2, dt=1e-3):
    space, props, _ = pymunk_space(Material(mu=mu), 1000.0, walls=FLOOR,
                                gravity=(math.sin(theta), -math.cos(theta)))
    body = add_disk(space, props, 20.0, 0.5)
    _pymunk_steps(space, t1, dt)
    v1 = body.velocity.x
    _pymunk_steps(space, t2 - t1, dt)
    return (body.velocity.x - v1) / (t2 - t1), body.velocity.x + 0.5 * body.angular_velocity


def _critical(slips, lo, hi, iterations):
    """Bisect the angle [rad] where ``slips(theta)`` turns True; returns it and the bracket."""
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if slips(mid) else (mid, hi)
    return 0.5 * (lo + hi), hi - lo


def incline(mu=0.5, rolling_deg=20.0, sliding_deg=65.0, tangential=("paper", "truncated")):
    """A disk released on an incline (gravity tilted over a flat floor).

    Rolling without slipping needs a friction force ``m g sin / 3`` (for
    ``I = m d^2 / 8``), so below ``tan(theta) = 3 mu`` it rolls at
    ``2/3 g sin(theta)`` and above it slides at ``g (sin - mu cos)``.
    """
    name = "2 incline"
    t1, t2 = 0.5, 1.0
    checks, traces = [], {}
    roll, slide = math.radians(rolling_deg), math.radians(sliding_deg)
    theory = {roll: 2.0 / 3.0 * math.sin(roll), slide: math.sin(slide) - mu * math.cos(slide)}
    # pymunk's one contact is solved exactly each step, and its normal impulse averages
    # m g cos(theta) dt even with the bounce (e g dt in, the same out): what remains is
    # the jitter of a single step's impulse against the t2 - t1 measured, 2 dt / (t2 - t1).
    pm_tol = 2.0 * 1e-3 / (t2 - t1)
    for theta, label in ((roll, "rolling"), (slide, "sliding")):
        deg = math.degrees(theta)
        for law in tangential:
            a, slip = _incline_dem(theta, mu, law, t1, t2)
            # The tangential spring's deflection settles within 2 m / gamma_s ~ 0.01 of
            # the start; over t2 - t1 its creep (m g / k_s ~ 1e-5 d) is 1e-4 of the travel.
            checks.append(check(name, f"a [g], {label} {deg:g} deg, tapbed {law}", a, NAN,
                                theory[theta], 1e-4, "rel",
                                "tangential spring creep ~ m g / k_s per travel"))
        a_pm, slip_pm = _incline_pymunk(theta, mu, t1, t2)
        checks.append(check(name, f"a [g], {label} {deg:g} deg, pymunk", NAN, a_pm,
                            theory[theta], pm_tol, "rel",
                            "one step's impulse jitter against the steps measured"))
        traces[label] = (deg, theory[theta])

    # The transition: bisect where the contact point slips by more than s_th after 1
    # sqrt(d/g). Slip grows at g (sin - 3 mu cos), whose slope in theta is
    # cos + 3 mu sin, so s_th blurs the angle by s_th / (cos + 3 mu sin).
    critical = math.atan(3.0 * mu)
    s_th = 1e-3
    blur = s_th / (math.cos(critical) + 3.0 * mu * math.sin(critical))
    lo, hi = critical - math.radians(5.0), critical + math.radians(5.0)
    found = {}
    for law in tangential:
        found[law] = _critical(lambda th: _incline_dem(th, mu, law, 0.0, 1.0)[1] > s_th,
                               lo, hi, 12)
    found["pymunk"] = _critical(lambda th: _incline_pymunk(th, mu, 0.0, 1.0)[1] > s_th,
                                lo, hi, 12)
    for law in tangential:
        angle, bracket = found[law]
        checks.append(check(name, f"critical angle [deg], tapbed {law}", math.degrees(angle),
                            NAN, math.degrees(critical), math.degrees(bracket + blur), "abs",
                            "bisection bracket + slip threshold"))
    angle, bracket = found["pymunk"]
    checks.append(check(name, "critical angle [deg], pymunk", NAN, math.degrees(angle),
                        math.degrees(critical), math.degrees(bracket + blur), "abs",
                        "bisection bracket + slip threshold"))
    traces["curve"] = [(math.degrees(th), _incline_dem(th, mu, tangential[0], t1, t2)[0],
                        _incline_pymunk(th, mu, t1, t2)[0])
                       for th in np.radians(np.linspace(5.0, 85.0, 17))]
    traces["mu"] = mu
    return SceneResult(name, tuple(checks), traces)


# At rest the contact oscillations (decay rate gamma_n / 2m = 150 sqrt(g/d)) are long
# gone after the hold time; what is left is slow motion below speed_tol, whose inertia is
# at most m speed_tol / hold_time per disk: the force balance holds to that fraction.
# The resting scenes hold every disk to speed_tol: the top disk of a column has one
# contact, and the rattler rule would leave it ten times that.
_EQ = Equilibrium(rattler_contacts=0)
BALANCE_TOL = _EQ.speed_tol / _EQ.hold_time
PYMUNK_REST_DT = 1e-3
"""pymunk's step for the resting scenes, [sqrt(d/g)] (impulses need no contact time)."""


def _dem_rest(cfg, x, y, duration):
    s = dem_state(cfg, x, y)
    settled = dem_run(s, cfg, duration, walls=ALL_WALLS, settle=True)
    # The rest criterion (speeds < speed_tol) lets a stack's slowest collective mode
    # ring with forces ~ k_n speed_tol / omega_mode; that mode damps at about
    # (gamma_n / 2m) (pi / 2n)^2, > 1 sqrt(g/d) for n <= 12 layers: `duration` more
    # leaves it below the balance tolerance.
    dem_run(s, cfg, duration, walls=ALL_WALLS)
    return s, _dem_loads(s, cfg), settled


def _dem_loads(state, cfg):
    # `measure` also wants a phi window 1.5 d inside each wall, which a box under
    # 3 d wide has not; the loads and counts come straight from the contact forces.
    c = contact_forces(state, cfg)
    fx, fy = c["wall_fx"], c["wall_fy"]
    return {"n_contacts": int(c["i"].size),
            "n_wall_contacts": int(np.count_nonzero(np.hypot(fx, fy) > 0)),
            "floor_fy": float(fy[:, 0].sum()), "left_fx": float(fx[:, 1].sum()),
            "left_fy": float(fy[:, 1].sum()), "right_fx": float(fx[:, 2].sum()),
            "right_fy": float(fy[:, 2].sum()), "height": float(np.max(state.y + 0.5))}


def _pymunk_rest(material, width, x, y, duration):
    """pymunk disks dropped from ``x, y`` and left ``duration``; the loads as `measure` has them."""
    space, props, _ = pymunk_space(material, width)
    bodies = [add_disk(space, props, xi, yi) for xi, yi in zip(x, y)]
    _pymunk_steps(space, duration, PYMUNK_REST_DT)
    pairs, wall_fx, wall_fy, _ = pymunk_contacts(bodies, PYMUNK_REST_DT)
    pos = np.array([(b.position.x, b.position.y) for b in bodies])
    return pos, {"n_contacts": pairs, "n_wall_contacts": int(np.count_nonzero(
        np.hypot(wall_fx, wall_fy) > 0)), "floor_fy": float(wall_fy[:, 0].sum()),
        "left_fx": float(wall_fx[:, 1].sum()), "left_fy": float(wall_fy[:, 1].sum()),
        "right_fx": float(wall_fx[:, 2].sum()), "right_fy": float(wall_fy[:, 2].sum()),
        "height": float(pos[:, 1].max() + 0.5)}


def mu_of(label):
    """The friction coefficient written as ``mu=...`` in a row label."""
    return float(label.split("mu=")[1].split(",")[0])


def _loads(name, label, n, dem, pm, frictional):
    """Floor share of the weight and the vertical force balance, both engines at rest.

    ``dem`` and ``pm`` are `measure`-like dicts (None where an engine is absent).
    """
    def share(m):
        return NAN if m is None else m["floor_fy"] / n

    def total(m):
        return NAN if m is None else (m["floor_fy"] + m["left_fy"] + m["right_fy"]) / n

    if frictional:
        # Wall friction at rest points whichever way the last slip left it (disks that
        # bounced up along a wall leave it pulling the bed down; under the paper's
        # Eq. 2 the untruncated zeta adds to that), so the floor share is reported, not
        # bounded; what must hold is Coulomb's |F_t| <= mu |F_n| at the walls.
        m = dem if dem is not None else pm
        push = abs(m["left_fx"]) + abs(m["right_fx"])
        rub = abs(m["left_fy"]) + abs(m["right_fy"])
        ratio = rub / push if push > 0 else 0.0
        first = check(name, f"wall friction / push, {label} (floor share {share(m):.3g})",
                      ratio if dem is not None else NAN, ratio if pm is not None else NAN,
                      mu_of(label), 0.0, "below", "Coulomb bound at the walls")
    else:
        first = check(name, f"floor share of weight, {label}", share(dem), share(pm), 1.0,
                      BALANCE_TOL, "abs", "frictionless walls carry no weight; rest inertia")
    return [first, check(name, f"(floor + walls) vertical / weight, {label}", total(dem),
                         total(pm), 1.0, BALANCE_TOL, "abs", "force balance; rest inertia")]


def column(n=8, width=2.2, gap=0.05, duration=10.0):
    """A vertical column of ``n`` disks centred in a box ``width`` wide, dropped by ``gap``.

    (`System` needs a box wider than two disks, so the column stands free of
    the walls.) Closed form: disk k at ``k + 1/2`` less the compressions
    ``(n - j) m g / k_n`` of the contacts below it; ``n - 1`` links and the
    floor; the whole weight on the floor, nothing on the walls.
    """
    name = "3 column"
    x = np.full(n, 0.5 * width)
    y = 0.5 + np.arange(n) * (1.0 + gap)
    k_n = Material().k_n
    # Contact j (j = 0 the floor) carries the n - j disks above it.
    soft_top = n - 0.5 - float(np.sum(np.arange(n, 0, -1))) / k_n
    rigid_top = n - 0.5
    cfg = SimConfig(system=System(n_particles=n, width=width), equilibrium=_EQ)
    s, m, settled = _dem_rest(cfg, x, y, duration)
    pos_pm, pm = _pymunk_rest(cfg.material, width, x, y, duration)
    checks = [
        check(name, "top disk height [d], tapbed (soft)", s.y[-1], NAN, soft_top, n * 1e-6,
              "abs", "static overlaps are in the theory; rest inertia ~ speed_tol dt"),
        check(name, "top disk height [d], pymunk (rigid)", NAN, pos_pm[-1, 1], rigid_top,
              n * PYMUNK_SLOP, "abs", "pymunk leaves up to its slop per contact"),
        check(name, "contacts (pairs + walls)", m["n_contacts"] + m["n_wall_contacts"],
              pm["n_contacts"] + pm["n_wall_contacts"], n, 0.0, "abs",
              "a count: n-1 links and the floor"),
        check(name, "side wall load [m g]", abs(m["left_fx"]) + abs(m["right_fx"]),
              abs(pm["left_fx"]) + abs(pm["right_fx"]), 0.0, BALANCE_TOL, "abs",
              "the column does not touch the walls"),
        *_loads(name, "column", n, m, pm, False),
        check(name, "settled, tapbed", float(settled), NAN, 1.0, 0.0, "abs",
              "mechanical equilibrium within the run"),
    ]
    traces = {"width": width, "tapbed": (s.x.copy(), s.y.copy()), "pymunk": pos_pm}
    return SceneResult(name, tuple(checks), traces)


def pile(n=24, width=4.39, seed=1, mu=0.5, tangential=("paper", "truncated"), duration=20.0):
    """``n`` disks dropped from a jittered grid into a box ``width`` wide and left to rest.

    No closed form for the arrangement; frictionless, the floor carries the
    whole weight; with friction the floor share is reported, not predicted:
    a bed a few layers deep, left as deposition leaves it, has wall friction
    of either sign (Janssen's support needs the friction mobilised: `silo`).
    The two engines' beds have the same height within a layer.
    """
    name = "3 pile"
    rng = np.random.default_rng(seed)
    cols = int((width - 1.0) / 1.5) + 1
    k = np.arange(n)
    x = 0.5 * (width - (cols - 1) * 1.5) + (k % cols) * 1.5 + rng.uniform(-0.2, 0.2, n)
    y = 1.5 + (k // cols) * 1.5 + rng.uniform(-0.2, 0.2, n)
    checks, traces = [], {"width": width}
    base = SimConfig(system=System(n_particles=n, width=width), equilibrium=_EQ)
    for mu_k, laws in ((0.0, ("paper",)), (mu, tangential)):
        pos_pm, pm = _pymunk_rest(base.replace(material={"mu": mu_k}).material, width, x, y,
                                  duration)
        traces[f"pymunk mu={mu_k:g}"] = pos_pm
        checks.extend(_loads(name, f"mu={mu_k:g}, pymunk", n, None, pm, mu_k > 0))
        for law in laws:
            cfg = base.replace(material={"mu": mu_k, "tangential": law})
            s, m, settled = _dem_rest(cfg, x, y, duration)
            label = f"mu={mu_k:g}, tapbed {law}"
            traces[label] = np.column_stack([s.x, s.y])
            checks.extend(_loads(name, label, n, m, None, mu_k > 0))
            # Different dynamics land the disks in different arrangements; a bed height
            # off by more than one layer (sqrt(3)/2 d) would be a different packing.
            checks.append(check(name, f"bed height [d], {label} vs pymunk", m["height"],
                                pm["height"], NAN, math.sqrt(3.0) / 2.0, "abs",
                                "arrangements differ; within one layer"))
    return SceneResult(name, tuple(checks), traces)


def _silo_start(n, width, polydispersity, seed):
    """Floor disks and beads of the silo: ``(x, y, d, n_floor)``, floor disks first, [d].

    The floor is a row of touching fixed disks, as wide as the box, so that
    no bead can slip between them; the beads, diameters uniform in ``1 +-
    polydispersity`` so that they do not crystallise, wait on a dilute grid.
    """
    rng = np.random.default_rng(seed)
    n_floor = max(2, int(round(width)))
    d_floor = width / n_floor
    x_floor = (np.arange(n_floor) + 0.5) * d_floor
    d = 1.0 + polydispersity * rng.uniform(-1.0, 1.0, n)
    spacing = 1.1 * (1.0 + polydispersity)
    cols = int((width - spacing) / spacing) + 1
    k = np.arange(n)
    x = 0.5 * (width - (cols - 1) * spacing) + (k % cols) * spacing
    y = d_floor + spacing + (k // cols) * spacing
    return (np.r_[x_floor, x], np.r_[np.full(n_floor, 0.5 * d_floor), y],
            np.r_[np.full(n_floor, d_floor), d], n_floor)


def _janssen(name, label, y, d, top, floor, push, rub, net, weight, width, mu, tilt=0.0):
    """Rows of a settled silo against Janssen, and its wall-push profile for the figure.

    ``y, d`` [d] are the beads'; ``top`` [d] the floor disks' tops; ``floor``
    [m g] the floor's vertical force on the bed; ``push, rub`` (N,) [m g] the
    walls' normal force and vertical friction on each bead; ``net`` (N,)
    [m g] each bead's vertical net force; ``weight`` [m g]; ``tilt`` [rad]
    how far the engine's wall normals may lean off horizontal.
    """
    # Summing the beads' forces, each at most the weight, rounds to n eps of it; a
    # leaning wall normal turns that fraction of the push into vertical force.
    residual = (float(np.sum(np.abs(net))) / weight + net.size * np.finfo(float).eps
                + tilt * float(np.sum(push)) / weight)
    share = floor / weight
    if mu == 0.0:
        # Without friction the walls push only sideways, so the floor must carry the
        # weight up to the unbalanced force left in the settled state: |sum of net
        # forces| <= sum of |net force| on each bead (Newton: the floor share is
        # exactly 1 + sum(net) / weight here). pymunk's impulses cancel gravity
        # within a step, ours leave the slow ringing the rest criterion allows.
        return [check(name, f"floor share of weight, {label} (residual {residual:.2g})",
                      *_engine(label, share), 1.0, residual, "abs",
                      "walls push sideways only; net force residual / weight")], None
    # The surface is rough and the floor a row of pockets: the fill height, from the
    # floor disks' tops to half a bead below the highest bead's top, is known to a bead.
    height = float(np.max(y + 0.5 * d)) - 0.5 - top
    depth = np.max(y + 0.5 * d) - 0.5 - y
    order = np.argsort(depth)
    z, cum = depth[order], np.cumsum(push[order])
    mu_w = float(np.sum(rub) / np.sum(push))
    rho_g_w = weight / height

    def misfit(lam):
        return float(np.sum((cum - janssen_wall_push(z, lam, rho_g_w, mu_w)) ** 2))

    lam = minimize_scalar(misfit, bounds=(0.1 * width, 1e3 * width), method="bounded").x
    k_janssen = width / (2.0 * mu_w * lam)
    theory = janssen_floor_share(height, lam)
    # Janssen's slice balance is a continuum: the walls' push comes as a few dozen
    # contact forces, whose independent scatter sqrt(sum f^2) on the total push moves
    # the floor share by mu_w times that, and the fill height is known to +- 1 d.
    scatter = mu_w * float(np.sqrt(np.sum(push ** 2))) / weight
    ends = max(abs(janssen_floor_share(height + s, lam) - theory) for s in (-1.0, 1.0))
    rows = [
        check(name, f"mobilised wall friction mu_w = rub / push, {label}",
              *_engine(label, mu_w), mu, 0.0, "below", "Coulomb: |F_t| <= mu F_n"),
        check(name, f"floor share of weight, {label} vs Janssen (H={height:.3g} d, "
              f"lambda={lam:.3g} d, K={k_janssen:.3g} fitted to the wall push)",
              *_engine(label, share), theory, scatter + ends, "abs",
              "wall-force scatter mu_w sqrt(sum f^2) + fill height +- 1 d"),
    ]
    profile = {"depth": z, "push": cum, "fit": janssen_wall_push(z, lam, rho_g_w, mu_w)}
    return rows, profile


def _engine(label, value):
    # (tapbed, pymunk) with the value in the column the label names.
    return (value, NAN) if "tapbed" in label else (NAN, value)


def silo(n=120, width=5.5, polydispersity=0.15, mu=0.5, slide=0.2, nu=0.05, seed=2,
         fill_time=15.0, settle_time=10.0):
    """Janssen's silo: ``n`` beads poured into a box ``width`` [d] wide on a rough floor.

    The beads fall from a dilute grid and settle; then the side walls slide up
    by ``slide`` [d] relative to the bed and the fixed floor (the box's quarter
    pulse of frequency ``nu`` [sqrt(g/d)], as Janssen experiments pull the tube
    or lower the piston), which turns the walls' friction upward wherever a
    bead rubs them; then the bed settles again. With friction the walls carry
    a share of the weight that Janssen's 2D slice balance predicts from
    ``lambda = W / (2 mu_w K)`` (`janssen_floor_share`): ``mu_w`` is the
    mobilised friction measured at the walls (beads also roll along them, so
    it is below ``mu``), ``K`` is fitted to the measured wall push vs depth
    (`janssen_wall_push`). Without friction the floor carries the weight.

    pymunk runs the same scene (fixed floor disks, side walls on a kinematic
    body sliding at the box's velocity); its friction is a rigid Coulomb cone
    without the DEM's tangential spring, so its mobilisation differs.
    """
    name = "3 silo"
    x0, y0, d0, nf = _silo_start(n, width, polydispersity, seed)
    walls = LEFT | RIGHT
    checks, traces = [], {"width": width, "profiles": {}}
    slide_time = 0.25 / nu  # the walls rise by `slide` and stop there
    omega = 2.0 * math.pi * nu
    for mu_k in (0.0, mu):
        cfg = SimConfig(system=System(n_particles=n + nf, width=width,
                                      polydispersity=polydispersity),
                        material=Material(mu=mu_k), equilibrium=_EQ)
        s = dem_state(cfg, x0, y0, d=d0, fixed=nf)
        dem_run(s, cfg, fill_time, walls=walls, settle=True)
        dem_run(s, cfg, slide_time, walls=walls, box=(slide, nu))
        settled = dem_run(s, cfg, settle_time, walls=walls, settle=True)
        c = contact_forces(s, cfg, walls=walls)
        on_bed = c["i"] >= nf
        from_floor = c["j"] < nf
        # Pairs come once each: the floor's force on a bead is +f where the bead is i
        # and -f where the floor disk is.
        floor = float(c["fy"][on_bed & from_floor].sum() - c["fy"][~on_bed & ~from_floor].sum())
        bed = slice(nf, None)
        push = np.abs(c["wall_fx"][bed, 1:]).sum(axis=1)
        rub = c["wall_fy"][bed, 1:].sum(axis=1)
        label = f"mu={mu_k:g}, tapbed"
        rows, profile = _janssen(name, label, s.y[bed], s.d[bed], d0[0], floor, push, rub,
                                 c["net_fy"][bed], float(s.mass[bed].sum()), width, mu_k)
        checks.extend(rows)
        checks.append(check(name, f"settled, {label}", float(settled), NAN, 1.0, 0.0, "abs",
                            "mechanical equilibrium within the run"))
        traces[label] = np.column_stack([s.x, s.y, s.d])
        if profile:
            traces["profiles"][label] = profile

        space, props, wall_props = pymunk_space(cfg.material, width, walls=walls,
                                                sliding_sides=True)
        for xf, yf, df in zip(x0[:nf], y0[:nf], d0[:nf]):
            add_fixed_disk(space, wall_props, xf, yf, df)
        bodies = [add_disk(space, props, xi, yi, d=di)
                  for xi, yi, di in zip(x0[nf:], y0[nf:], d0[nf:])]
        sides = next(b for b in space.bodies if b.body_type == b.KINEMATIC)
        _pymunk_steps(space, fill_time, PYMUNK_REST_DT)
        for k in range(int(round(slide_time / PYMUNK_REST_DT))):
            # The box's velocity at the middle of the step, as the DEM samples it.
            sides.velocity = (0.0, slide * omega * math.cos(omega * (k + 0.5) * PYMUNK_REST_DT))
            space.step(PYMUNK_REST_DT)
        sides.velocity = (0.0, 0.0)
        _pymunk_steps(space, settle_time, PYMUNK_REST_DT)
        _pairs, wall_fx, wall_fy, net_fy = pymunk_contacts(bodies, PYMUNK_REST_DT)
        pos = np.array([(b.position.x, b.position.y) for b in bodies])
        label = f"mu={mu_k:g}, pymunk"
        rows, profile = _janssen(name, label, pos[:, 1], d0[nf:], d0[0],
                                 float(wall_fy[:, 0].sum()), np.abs(wall_fx[:, 1:]).sum(axis=1),
                                 wall_fy[:, 1:].sum(axis=1), net_fy, float(np.sum(d0[nf:] ** 2)),
                                 width, mu_k, tilt=PYMUNK_WALL_TILT)
        checks.extend(rows)
        traces[label] = np.column_stack([np.r_[x0[:nf], pos[:, 0]], np.r_[y0[:nf], pos[:, 1]],
                                         d0])
        if profile:
            traces["profiles"][label] = profile
    return SceneResult(name, tuple(checks), traces)


def _pymunk_collide(space, a, b, duration, dt):
    """Step until ``duration``; returns the line of centres at impact (pymunk's normal)."""
    normal = None
    for _ in range(int(round(duration / dt))):
        space.step(dt)
        r = b.position - a.position
        if normal is None and r.length < 1.0:
            normal = np.array(r.normalized())
    return normal


def _dem_collide(s, cfg, duration):
    """Sample every step; returns the samples and the index of the first after contact."""
    t, xs, ys, vx, vy, w = dem_run(s, cfg, duration, gravity=(0.0, 0.0), walls=0,
                                   sample=cfg.integration.dt)
    touching = np.hypot(xs[:, 1] - xs[:, 0], ys[:, 1] - ys[:, 0]) < 1.0
    end = int(np.argmax(touching)) + int(np.argmin(touching[np.argmax(touching):]))
    return (t, xs, ys, vx, vy, w), end


def oblique(u_n=0.01, u_t=0.03, mu=0.5):
    """Two disks meeting at relative normal speed ``u_n`` and slip ``u_t`` [sqrt(g d)].

    ``u_t > 6 J_t / m`` keeps the contact sliding throughout, so the friction
    impulse is ``mu`` times the normal one: ``mu J_n`` for pymunk's rigid
    impulse, ``mu integral |F_n| dt`` for the paper's Eq. 2 (the unclipped
    dashpot's attractive tail also rubs, `normal_force_variation`). B starts
    offset by ``u_t gap / u_n`` so that the line of centres lies along x as
    the disks touch; the outgoing normal velocity is taken along the line of
    centres where each engine's contact ends (pymunk: at impact).

    Small speeds keep the geometry out of the comparison: the pair turns by
    ``u_t t_c / d`` while our soft contact lasts ``t_c = pi / omega_d``, which
    adds a centripetal ``< u_t^2 t_c / d`` to the normal velocity and tilts the
    normal impulse into the slip direction by that angle. (At ``u_n = 0.1,
    u_t = 0.3`` and a 1e-3 d gap without the offset, the normal at impact was
    tilted by ``u_t gap / u_n = 3e-3``, and the outgoing slip's share of that
    tilt read as pymunk's normal velocity coming out 14% below ``e u_n``.)
    """
    name = "4 oblique"
    material = Material(mu=mu)
    k_n, gamma_n, m_eff = material.k_n, material.gamma_n, 0.5
    # The disks touch half-way through the 11th step: a touch on a step boundary
    # would put pymunk's first overlap (and tilt) right at the u_t dt bound.
    gap = 10.5 * u_n * PYMUNK_DT
    offset = u_t * gap / u_n
    va, vb = np.array([0.5 * u_n, 0.5 * u_t]), np.array([-0.5 * u_n, -0.5 * u_t])
    duration = gap / u_n + 3.0 * math.pi / _theory_omega(k_n, gamma_n, m_eff)
    checks, traces = [], {}

    cfg = SimConfig(system=System(n_particles=2, width=100.0), material=material)
    dt = cfg.integration.dt
    s = dem_state(cfg, [50.0, 51.0 + gap], [50.0, 50.0 + offset], vx=[va[0], vb[0]],
                  vy=[va[1], vb[1]])
    (t, xs, ys, vx, vy, w), end = _dem_collide(s, cfg, duration)
    normal = np.array([xs[end, 1] - xs[end, 0], ys[end, 1] - ys[end, 0]])
    normal /= np.linalg.norm(normal)
    traces["tapbed"] = (xs, ys)
    e_dt = restitution(k_n, gamma_n, m_eff, dt)
    beta_dt = 0.5 * gamma_n / m_eff * dt
    j_t, tail = (mu * v for v in normal_force_variation(k_n, gamma_n, m_eff, u_n, dt))
    t_c = math.pi / _theory_omega(k_n, gamma_n, m_eff)
    turn = u_t * t_c  # [rad] the line of centres turns while the contact lasts
    j_n = m_eff * (1.0 + e_dt) * u_n
    # The contact ends scale the outgoing normal velocity by (1 +- beta dt) each
    # (`restitution_band`); the entry scales the whole oscillation, so the rubbing's
    # 2 |v_min| by (1 +- beta dt), and the half-step samples of v miss its extremum by
    # (omega_0 dt)^2 at most; the exit changes the rubbing by the e' u_n change.
    v_tol = e_dt * u_n * ((1.0 + beta_dt) ** 2 - 1.0)
    jt_tol = 2.0 * tail * (beta_dt + k_n / m_eff * dt ** 2) + mu * m_eff * v_tol
    dem = {"normal": ((vx[end, 1] - vx[end, 0]) * normal[0]
                      + (vy[end, 1] - vy[end, 0]) * normal[1], e_dt * u_n,
                      v_tol + u_t * turn, "e' of the step map +- beta dt per end; "
                      "centripetal u_t^2 t_c"),
           "spin A": (w[-1, 0], -4.0 * j_t, 4.0 * jt_tol,
                      "J_t = mu int |F_n| dt of the step map; entry phase"),
           "spin B": (w[-1, 1], -4.0 * j_t, 4.0 * jt_tol, "same impulse on B"),
           "slip A": (vy[-1, 0], 0.5 * u_t - j_t, jt_tol + j_n * turn,
                      "friction against the slip; normal impulse tilted by u_t t_c")}

    space, props, _ = pymunk_space(material, 100.0, walls=0, gravity=(0.0, 0.0))
    a = add_disk(space, props, 50.0, 50.0, *va)
    b = add_disk(space, props, 51.0 + gap, 50.0 + offset, *vb)
    rows = _pymunk_steps(space, gap / u_n - 2.0 * PYMUNK_DT, PYMUNK_DT, every=PYMUNK_DT,
                         bodies=[a, b])
    n_pm = _pymunk_collide(space, a, b, duration - rows[-1, 0], PYMUNK_DT)
    traces["pymunk"] = rows
    e = restitution(k_n, gamma_n, m_eff)
    jn_pm = m_eff * (1.0 + e) * u_n
    # One impulse resolves the contact exactly (a circle's normal and tangent do not
    # couple); it acts along the line of centres at the first overlapping step, up to
    # u_t dt / d off x, so v_in . n is u_n within u_t^2 dt / d.
    tilt = u_t * PYMUNK_DT
    dv = b.velocity - a.velocity
    pm = {"normal": (dv.x * n_pm[0] + dv.y * n_pm[1], e * u_n, e * u_t * tilt,
                     "e closed form; v_in . n within u_t^2 dt of u_n"),
          "spin A": (a.angular_velocity, -4.0 * mu * jn_pm,
                     4.0 * mu * m_eff * (1.0 + e) * u_t * tilt, "J_t = mu J_n"),
          "spin B": (b.angular_velocity, -4.0 * mu * jn_pm,
                     4.0 * mu * m_eff * (1.0 + e) * u_t * tilt, "same impulse on B"),
          "slip A": (a.velocity.y, 0.5 * u_t - mu * jn_pm,
                     (mu * m_eff * (1.0 + e) * u_t + jn_pm) * tilt,
                     "friction against the slip; normal tilted by u_t dt")}
    labels = {"normal": "relative normal velocity out [sqrt(g d)]",
              "spin A": "A spin out [sqrt(g/d)]", "spin B": "B spin out [sqrt(g/d)]",
              "slip A": "A slip velocity out [sqrt(g d)]"}
    # Friction on A points against its slip (-y); it spins A clockwise and B alike:
    # torque r x F with the contact at +x of A and -x of B (I = m d^2 / 8: w = 4 J_t).
    for engine, rows_ in (("tapbed", dem), ("pymunk", pm)):
        for key, (value, theory, tol, why) in rows_.items():
            pair = (value, NAN) if engine == "tapbed" else (NAN, value)
            checks.append(check(name, f"{labels[key]}, {engine}", *pair, theory, tol, "abs",
                                why))
    return SceneResult(name, tuple(checks), traces)


def _theory_omega(k_n, gamma_n, m_eff):
    # omega_d of the continuous contact, [sqrt(g/d)].
    return math.sqrt(k_n / m_eff - (0.5 * gamma_n / m_eff) ** 2)
