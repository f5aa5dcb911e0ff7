"""Synthetic input tables for the compare tests, seeded, shaped like the paper's physics.

The model (sim units: nu in sqrt(g/d), Sigma in m g d): with
x = ln(Gamma / Gamma_min(nu)) and Gamma_min = 17.4 (nu / 0.5)^0.5 (17.4 is the
geometric mean of 4.9 and 61.5, the paper's pair of equal-phi states at nu 0.5),

- phi = phi_min(nu) + 0.01 x^2, phi_min = 0.80 + 0.01 nu (deeper at lower nu);
- Delta phi = 0.004 + 0.002 x^2 (a minimum at Gamma_min);
- Tr Sigma = T0 (1 + 0.25 x), increasing with Gamma, lower at higher nu;
- master curves: Sigma_xx = Tr (0.2 + 0.1 Tr / T0), Sigma_yy = Tr - Sigma_xx,
  Sigma_xy = 0.05 (T* - Tr), zero at Gamma = 2 Gamma_min > Gamma_min;
- Delta Tr Sigma = 300 + 100 x^2, carried mostly by Sigma_xx;
- optionally, the share of the weight held by the walls' friction
  0.1 (T* - Tr) / T0, of Sigma_xy's sign;
- taps are AR(1) about these means (coefficient 0.3), after a compaction
  transient from phi - 0.02 with a decay time of 8 taps.

Each factory takes ``**changes`` that replace parts of the model, so a test can
build data that must fail a claim.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest

N_PARTICLES = 512
T0 = 1.0e4
T_STAR = T0 * (1 + 0.25 * math.log(2.0))
AR = 0.3


def model(gamma, nu, **changes):
    """Steady-state means and fluctuations of the synthetic bed at (gamma, nu)."""
    gamma_min = changes.get("gamma_min", lambda n: 17.4 * (n / 0.5) ** 0.5)(nu)
    x = math.log(gamma / gamma_min)
    phi = changes.get("phi", lambda x_, n: 0.80 + 0.01 * n + 0.01 * x_ ** 2)(x, nu)
    tr = changes.get("tr", lambda x_, n: T0 * (1 + 0.25 * x_))(x, nu)
    sxx = changes.get("sxx", lambda t, n: t * (0.2 + 0.1 * t / T0))(tr, nu)
    sxy = 0.05 * (T_STAR - tr)
    return {"wall": changes.get("wall", lambda t: 0.1 * (T_STAR - t) / T0)(tr),
        "phi": phi, "dphi": changes.get("dphi", lambda x_: 0.004 + 0.002 * x_ ** 2)(x),
        "tr": tr, "sxx": sxx, "syy": tr - sxx, "sxy": sxy,
        "dtr": changes.get("dtr", lambda x_: 300.0 + 100.0 * x_ ** 2)(x),
    }


def ar1(rng, n, a=AR):
    """Unit-variance AR(1) noise."""
    e = rng.standard_normal(n) * math.sqrt(1 - a * a)
    out = np.empty(n)
    out[0] = rng.standard_normal()
    for i in range(1, n):
        out[i] = a * out[i - 1] + e[i]
    return out


def sim_taps(rng, segments, measured_from=0, wall_forces=False, **changes):
    """taps.csv columns (a DataFrame) for a protocol of (gamma, nu, taps) segments.

    With ``wall_forces`` also ``floor_fy, left_fy, right_fy`` [m g]: the walls'
    friction holds up the share ``wall`` of the weight (by default of the same
    sign as Sigma_xy, zero at 2 Gamma_min).
    """
    frames = []
    for seg, (gamma, nu, taps) in enumerate(segments):
        m = model(gamma, nu, **changes)
        k = np.arange(taps)
        relax = np.exp(-k / 8.0) if seg == 0 else np.exp(-k / 3.0)
        phi = m["phi"] - 0.02 * relax + m["dphi"] * ar1(rng, taps)
        sxx = m["sxx"] + 0.95 * m["dtr"] * ar1(rng, taps)
        syy = m["syy"] + 0.2 * m["dtr"] * ar1(rng, taps)
        sxy = m["sxy"] + 0.05 * m["dtr"] * ar1(rng, taps)
        volume = N_PARTICLES * math.pi / 4 / phi
        frames.append(pd.DataFrame({
            "segment": seg, "gamma": gamma, "nu": nu, "phi": phi,
            "Sigma_xx": sxx, "Sigma_xy": sxy, "Sigma_yx": sxy + 1e-3, "Sigma_yy": syy,
            "sigma_xx": sxx / volume, "sigma_xy": sxy / volume, "sigma_yx": sxy / volume,
            "sigma_yy": syy / volume, "n_contacts": 1000, "z": 3.1 + phi,
            "kinetic_energy": 1e-9, "settle_time": 20.0, "settled": True}))
        if wall_forces:
            # The weight (N m g) shared between the floor and the walls' friction.
            share = m["wall"] + 0.02 * ar1(rng, taps)
            frames[-1]["floor_fy"] = N_PARTICLES * (1 - share)
            frames[-1]["left_fy"] = frames[-1]["right_fy"] = 0.5 * N_PARTICLES * share
    df = pd.concat(frames, ignore_index=True)
    df.insert(0, "tap", np.arange(1, len(df) + 1))
    df["measured"] = df["tap"] > measured_from
    return df


GAMMAS = (2.0, 3.3, 5.3, 8.7, 14.0, 23.0, 38.0, 62.0, 100.0)


@pytest.fixture
def make_sweep(tmp_path):
    """Factory: write a sweep folder and return its path."""
    def make(name="sweep", nus=(0.5, 1.0, 2.0), gammas=GAMMAS, replicas=3, equilibration=40,
             measured=100, history=True, seed=1, wall_forces=False, **changes):
        rng = np.random.default_rng(seed)
        frames = []
        for nu in nus:
            for gamma in gammas:
                for r in range(replicas):
                    df = sim_taps(rng, [(gamma, nu, equilibration + measured)], equilibration,
                                  wall_forces, **changes)
                    df.insert(0, "run", f"g{gamma:g}_nu{nu:g}_r{r}")
                    df.insert(1, "replica", r)
                    frames.append(df)
        if history:
            df = sim_taps(rng, [(4.9, 0.5, 200), (61.5, 0.5, 800), (4.9, 0.5, 200)], 0,
                          wall_forces, **changes)
            df.insert(0, "run", "history")
            df.insert(1, "replica", 0)
            frames.append(df)
        out = tmp_path / name
        out.mkdir()
        table = pd.concat(frames, ignore_index=True)
        cols = ["run", "replica", "measured"] + [c for c in table.columns
                                                 if c not in ("run", "replica", "measured")]
        table[cols].to_csv(out / "sweep.csv", index=False)
        (out / "sweep.json").write_text(json.dumps({"seed": seed}))
        return out
    return make


def exp_model_phi(gamma, nu):
    """Experimental phi: minimum at Gamma_min = 15 (nu / 30 Hz)^0.5, same rescaled shape as sim."""
    x = math.log(gamma / (15.0 * (nu / 30.0) ** 0.5))
    return (0.82 + 0.0004 * nu) * (1 + 0.0125 * x * x)


@pytest.fixture
def make_experiment(tmp_path):
    """Factory: write a processed experiment folder (phi.csv, overlays/) and return its path."""
    def make(name="exp", nus=(30.0, 50.0), gammas=(4.8, 8.0, 12.0, 15.0, 20.0, 28.0, 40.0),
             taps=150, seed=2, overlays=True, phi=exp_model_phi):
        import matplotlib.image
        rng = np.random.default_rng(seed)
        out = tmp_path / name
        (out / "overlays").mkdir(parents=True)
        rows = []
        for nu in nus:
            for gamma in gammas:
                run = f"run_{nu:g}Hz_G{gamma:g}"
                k = np.arange(taps)
                values = phi(gamma, nu) - 0.01 * np.exp(-k / 10.0) + 0.002 * ar1(rng, taps)
                for i in range(taps):
                    image = f"{run}_tap{i + 1:04d}.png"
                    bad = i == 7
                    rows.append({
                        "run": run, "tap": i + 1, "image": image,
                        "gamma": gamma * (1 + 0.02 * rng.standard_normal()),
                        "nu": nu * (1 + 0.005 * rng.standard_normal()),
                        "phi": np.nan if bad else values[i], "n_beads": 500, "px_per_mm": 20.0,
                        "status": "error" if bad else "ok",
                        "error": "no beads found" if bad else ""})
                if overlays:
                    # As tapbed process lays them out: overlays/<run>/<image stem>.png.
                    picture = rng.random((30, 40, 3))
                    (out / "overlays" / run).mkdir()
                    matplotlib.image.imsave(out / "overlays" / run / f"{run}_tap{taps:04d}.png",
                                            picture)
        pd.DataFrame(rows).to_csv(out / "phi.csv", index=False)
        (out / "process.json").write_text(json.dumps({"version": "test"}))
        return out
    return make


@pytest.fixture
def ar1_series():
    """Factory: unit-variance AR(1) series ``(rng, n, a)``."""
    return ar1
