"""The cross-check scenes: each in our DEM, in pymunk, and against a closed form.

Every scene returns a `SceneResult`. Tolerances are computed next to each
check from the parameters and the numerics (``gamma_n dt / m_eff`` is the
bound on how far a single collision's restitution under half-step damping
may sit from the closed form: the dashpot's force jump at contact start and
end falls anywhere within a step).
"""

import math

import numpy as np

from sim import SimConfig
from sim.config import Equilibrium, Integration, Material, System
from sim.forces import ALL_WALLS, FLOOR
from sim.measure import contact_forces

from ._engines import PYMUNK_SLOP, add_disk, dem_run, dem_state, pymunk_contacts, pymunk_space
from ._table import SceneResult, check
from ._theory import bounce_with_gravity, normal_force_variation, restitution

__all__ = ["column", "drop", "incline", "oblique", "pile"]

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


def drop(h0=10.0, bounces=2, dts=(1.0e-4, 1.0e-5)):
    """A disk dropped from ``h0`` [d] above contact onto the floor: bounce heights.

    tapbed's theory is the spring-dashpot with gravity acting during the
    contact (`bounce_with_gravity`); pymunk's is ``h_k = e^{2k} h0`` with the
    gravity-free closed form ``e`` (an instantaneous impulse).
    """
    name = "1 drop"
    material = Material()
    e = restitution(material.k_n, material.gamma_n, 1.0)
    checks, traces = [], {}
    v = math.sqrt(2.0 * h0)
    soft = []
    for _ in range(bounces):
        v, _tc = bounce_with_gravity(material.k_n, material.gamma_n, 1.0, v)
        soft.append(0.5 * v ** 2)
    rigid = [h0 * e ** (2 * k) for k in range(1, bounces + 1)]
    duration = math.sqrt(2.0 * h0) * (1.0 + 2.0 * e * (1.0 + e + e ** 2)) + 0.05
    for dt in dts:
        cfg = SimConfig(system=System(n_particles=1, width=20.0),
                        integration=Integration(dt=dt), material=material)
        s = dem_state(cfg, [10.0], [0.5 + h0])
        t, _x, y, *_ = dem_run(s, cfg, duration, walls=FLOOR, sample=1e-3)
        traces[f"tapbed dt={dt:g}"] = (t, y[:, 0])
        apex = _apexes(y[:, 0])
        for k in range(bounces):
            # The dashpot force jumps by gamma_n v as the contact opens and as it closes;
            # each jump falls anywhere within a step, so one collision's e may be off by
            # 2 gamma_n dt / m (m_eff = m on the floor), and h_k ~ e^{2k}.
            tol = 2 * (k + 1) * 2.0 * material.gamma_n * dt / 1.0
            checks.append(check(name, f"h{k + 1} [d], tapbed dt={dt:g} (soft, g in contact)",
                                apex[k] if k < len(apex) else NAN, NAN, soft[k], tol, "rel",
                                "each collision's e within 2 gamma_n dt/m of the closed form"))
    space, props = pymunk_space(material, 20.0, walls=FLOOR)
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
    traces["theory"] = (rigid, soft)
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
    space, props = pymunk_space(Material(mu=mu), 1000.0, walls=FLOOR,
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
_EQ = Equilibrium()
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
    space, props = pymunk_space(material, width)
    bodies = [add_disk(space, props, xi, yi) for xi, yi in zip(x, y)]
    _pymunk_steps(space, duration, PYMUNK_REST_DT)
    pairs, wall_fx, wall_fy = pymunk_contacts(bodies, PYMUNK_REST_DT)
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
    cfg = SimConfig(system=System(n_particles=n, width=width))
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
    whole weight; with friction the walls carry part of it (Janssen), and
    the two engines' beds have the same height within a layer.
    """
    name = "3 pile"
    rng = np.random.default_rng(seed)
    cols = int((width - 1.0) / 1.5) + 1
    k = np.arange(n)
    x = 0.5 * (width - (cols - 1) * 1.5) + (k % cols) * 1.5 + rng.uniform(-0.2, 0.2, n)
    y = 1.5 + (k // cols) * 1.5 + rng.uniform(-0.2, 0.2, n)
    checks, traces = [], {"width": width}
    base = SimConfig(system=System(n_particles=n, width=width))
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


def oblique(u_n=0.1, u_t=0.3, mu=0.5):
    """Two disks meeting at relative normal speed ``u_n`` and slip ``u_t`` [sqrt(g d)].

    ``u_t > 6 J_t / m`` keeps the contact sliding throughout, so the friction
    impulse is ``mu`` times the normal one: ``mu J_n`` for pymunk's rigid
    impulse, ``mu integral |F_n| dt`` for the paper's Eq. 2 (the unclipped
    dashpot's attractive tail also rubs, `normal_force_variation`).
    """
    name = "4 oblique"
    material = Material(mu=mu)
    e = restitution(material.k_n, material.gamma_n, 0.5)
    j_n = 0.5 * (1.0 + e) * u_n
    laws = {"tapbed": mu * normal_force_variation(material.k_n, material.gamma_n, 0.5, u_n),
            "pymunk": mu * j_n}
    # Disk A at the origin moving +x (normal) and +y (slip), B one diameter away.
    va, vb = np.array([0.5 * u_n, 0.5 * u_t]), np.array([-0.5 * u_n, -0.5 * u_t])
    gap = 1e-3
    cfg = SimConfig(system=System(n_particles=2, width=100.0), material=material)
    s = dem_state(cfg, [50.0, 51.0 + gap], [50.0, 50.0], vx=[va[0], vb[0]], vy=[va[1], vb[1]])
    t, xs, ys, vx, vy, w = dem_run(s, cfg, 0.1, gravity=(0.0, 0.0), walls=0, sample=1e-3)
    space, props = pymunk_space(material, 100.0, walls=0, gravity=(0.0, 0.0))
    a = add_disk(space, props, 50.0, 50.0, *va)
    b = add_disk(space, props, 51.0 + gap, 50.0, *vb)
    rows = _pymunk_steps(space, 0.1, PYMUNK_DT, every=1e-3, bodies=[a, b])
    out = {"tapbed": (vx[-1], vy[-1], w[-1]),
           "pymunk": (np.array([a.velocity.x, b.velocity.x]),
                      np.array([a.velocity.y, b.velocity.y]),
                      np.array([a.angular_velocity, b.angular_velocity]))}
    # The DEM's contact lasts t_c = pi / omega_d; the slip turns the normal by
    # u_t t_c / d meanwhile, tilting the impulse by that angle; and the dashpot's two
    # force jumps misplace up to 2 gamma_n dt / m_eff of it.
    beta = material.gamma_n
    t_c = math.pi / math.sqrt(material.k_n / 0.5 - beta ** 2)
    checks = []
    for engine in ("tapbed", "pymunk"):
        vxo, vyo, wo = out[engine]
        j_t = laws[engine]
        if engine == "tapbed":
            tol = (u_t * t_c + 2.0 * material.gamma_n * 1e-4 / 0.5) * j_n
        else:
            # pymunk's bounce comes out 1e-3 u_n short of e u_n here (its sequential
            # impulses with warm starting); an allowance, not derived from its model.
            tol = 1e-2 * u_n
        pair = {"tapbed": NAN, "pymunk": NAN}

        def row(q, value, theory, why, tol=tol):
            pair_v = dict(pair, **{engine: value})
            checks.append(check(name, f"{q}, {engine}", pair_v["tapbed"], pair_v["pymunk"],
                                theory, tol, "abs", why))

        row("relative normal velocity out [sqrt(g d)]", vxo[1] - vxo[0], e * u_n,
            "e closed form; normal turns by u_t t_c / d")
        # Friction on A points against its slip (-y); it spins A clockwise and B alike:
        # torque r x F with the contact at +x of A and -x of B.
        row("A spin out [sqrt(g/d)]", wo[0], -0.5 * j_t * 8.0,
            f"J_t = {'mu int |F_n| dt' if engine == 'tapbed' else 'mu J_n'}")
        row("B spin out [sqrt(g/d)]", wo[1], -0.5 * j_t * 8.0, "same impulse on B")
        row("A slip velocity out [sqrt(g d)]", vyo[0], 0.5 * u_t - j_t,
            "friction impulse against the slip")
    traces = {"tapbed": (xs, ys), "pymunk": rows}
    return SceneResult(name, tuple(checks), traces)
