"""The paper's claims, each checked against the data at hand with a verdict and its numbers.

A verdict is one of ``"supported"``, ``"not supported"`` or ``"not enough
data"``; the last always says what is missing. The rules, in words (the same
text goes into the report next to each verdict):

- differences between two estimates count when they exceed 2 combined error
  bars (about 95% two-sided for Gaussian errors); equal phi means within 2;
- "different Tr Sigma" and "the state is not recovered" need 3 error bars,
  because several pairs are tried and the best is reported (a look-elsewhere
  margin);
- a minimum is "resolved" when the curve rises by at least 2 error bars on
  both sides and at least half of the bootstrap replicates also have it;
- two Gamma values are "near" when ``|ln ratio|`` is within 2 combined error
  bars or one grid step of the sweep, whichever is larger (the grid limits
  how well a position can be known);
- curves "collapse" when the collapse ratio D (rms difference / rms
  variation, see `compare.collapse_metric`) is at most 0.3, i.e. one master
  curve carries about 90% of their variance; when D is larger but the
  differences are within the error bars (chi^2 per point <= 2) the data
  cannot tell and the verdict is "not enough data";
- "dominated by Delta Sigma_xx": the median ratio Delta Sigma_xx /
  Delta Sigma_yy is at least 2, so Sigma_xx carries at least 80% of the
  variance of the trace when the two are uncorrelated (the paper reports ~5).
"""

import math
from dataclasses import dataclass

import numpy as np

from ._collapse import Curve, collapse_metric, rescale
from ._minimum import count_minima, fit_minimum, zero_crossing

__all__ = ["SUPPORTED", "NOT_SUPPORTED", "NOT_ENOUGH", "Claim", "curve_minima", "evaluate_claims",
           "rescaled_curves", "COLLAPSE_MAX", "SIGNIFICANT"]

SUPPORTED = "supported"
NOT_SUPPORTED = "not supported"
NOT_ENOUGH = "not enough data"

SIGNIFICANT = 2.0
"""Error bars for a difference to count."""
STRICT = 3.0
"""Error bars for the best of several tried pairs to count."""
COLLAPSE_MAX = 0.3
"""Largest collapse ratio D called a collapse."""
CHI2_NOISE = 2.0
"""chi^2 per point up to which differences between curves are taken as noise."""
SEARCH_FACTOR = 4.0
"""Delta phi's minimum is looked for within this factor of Gamma_min: wide enough
for two grid steps of a sweep spaced by ~1.6 on each side, narrow enough to keep
out the low-Gamma rise and the high-Gamma maximum of Delta phi the paper shows."""
_TOO_FEW = "a minimum needs at least 3"
XX_DOMINANCE = 2.0
"""Median Delta Sigma_xx / Delta Sigma_yy above which Sigma_xx dominates."""


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what the data say.

    Attributes
    ----------
    key : str
        Short identifier.
    claim : str
        The claim, in the paper's terms.
    data : str
        Which data it was checked on.
    verdict : str
        `SUPPORTED`, `NOT_SUPPORTED` or `NOT_ENOUGH`.
    evidence : str
        The numbers behind the verdict.
    missing : str
        What data would decide it (for `NOT_ENOUGH`), else empty.
    rule : str
        How the verdict was decided.
    """

    key: str
    claim: str
    data: str
    verdict: str
    evidence: str
    missing: str
    rule: str


def _pm(v, e, digits=4):
    if not math.isfinite(e):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} ± {e:.2g}"


def _combine(verdicts):
    """Overall verdict over several nu: any refutation wins, then any gap."""
    if NOT_SUPPORTED in verdicts:
        return NOT_SUPPORTED
    if NOT_ENOUGH in verdicts or not verdicts:
        return NOT_ENOUGH
    return SUPPORTED


def _curves(states, source):
    """(nu, row indices sorted by Gamma) for each nu of one source."""
    if states is None or states.table.empty:
        return []
    t = states.table
    out = []
    for nu in sorted(t.loc[t["source"] == source, "nu"].unique()):
        idx = t.index[(t["source"] == source) & (t["nu"] == nu)]
        out.append((float(nu), idx[np.argsort(t.loc[idx, "gamma"].to_numpy())].to_numpy()))
    return out


def _fit(states, idx, q, kind="mean", **kw):
    t = states.table
    col = q if kind == "mean" else f"{q}_delta"
    boot = None
    if states.boot is not None and (q, kind) in states.boot:
        boot = states.boot[(q, kind)][:, idx]
    return fit_minimum(t.loc[idx, "gamma"].to_numpy(), t.loc[idx, col].to_numpy(),
                       t.loc[idx, f"{col}_err"].to_numpy(), boot, quantity=
                       {"mean": q, "delta": f"Delta {q}"}[kind], **kw)


def curve_minima(states, source, quantity="phi", kind="mean"):
    """The minimum of each nu's curve of one source.

    Parameters
    ----------
    states : States
    source : str
        ``"simulation"`` or ``"experiment"``.
    quantity : str
        Column, e.g. ``"phi"`` or ``"Tr_Sigma"``.
    kind : str
        ``"mean"`` (the curve of means) or ``"delta"`` (of fluctuations).

    Returns
    -------
    dict
        nu -> MinimumFit.
    """
    return {nu: _fit(states, idx, quantity, kind, nu=nu) for nu, idx in _curves(states, source)}


def _grid_step(gamma):
    lg = np.diff(np.log(np.sort(np.asarray(gamma, dtype=float))))
    return float(np.median(lg)) if len(lg) else math.nan


def _near(g1, e1, g2, e2, step):
    """|ln(g1/g2)| within max(2 combined log errors, one grid step)."""
    d = abs(math.log(g1 / g2))
    sig = math.hypot(e1, e2) if math.isfinite(e1) and math.isfinite(e2) else 0.0
    tol = max(SIGNIFICANT * sig, step if math.isfinite(step) else 0.0)
    return d <= tol, d, tol


def _no_data(key, claim, data, what):
    return Claim(key, claim, data, NOT_ENOUGH, "", what, "")


def _minimum_exists(minima, source, key, claim, unit):
    rule = ("interior minimum of a local quadratic in ln Gamma, rising by >= 2 error bars on "
            "both sides and present in >= 50% of bootstrap replicates")
    if not minima:
        return _no_data(key, claim, source, f"no {source} data given")
    parts, verdicts, missing = [], [], []
    for nu, f in minima.items():
        if not f.found:
            too_few = _TOO_FEW in f.message
            verdicts.append(NOT_ENOUGH if too_few else NOT_SUPPORTED)
            parts.append(f"nu={nu:.3g}{unit}: {f.message}")
            if too_few:
                missing.append(f"at least 3 Gamma values at nu={nu:.3g}")
        elif f.resolved:
            verdicts.append(SUPPORTED)
            parts.append(f"nu={nu:.3g}{unit}: phi_min={_pm(f.value_min, f.value_min_err)} at "
                         f"Gamma_min={_pm(f.gamma_min, f.gamma_min_err, 3)} "
                         f"(rise {f.z_low:.1f}/{f.z_high:.1f} error bars)")
        else:
            verdicts.append(NOT_ENOUGH)
            parts.append(f"nu={nu:.3g}{unit}: lowest at Gamma={f.gamma_min:.3g} but rise only "
                         f"{f.z_low:.1f}/{f.z_high:.1f} error bars, bootstrap {f.boot_found:.0%}")
            missing.append(f"more taps or runs around Gamma={f.gamma_min:.3g} at nu={nu:.3g}")
    v = _combine(verdicts)
    return Claim(key, claim, source, v, "; ".join(parts),
                 "; ".join(missing) if v == NOT_ENOUGH else "", rule)


def _ordered(minima, source, key, claim, unit, value):
    """Gamma_min (value="gamma") or phi_min (value="phi") increasing with nu."""
    if not minima:
        return _no_data(key, claim, source, f"no {source} data given")
    ok = [(nu, f) for nu, f in minima.items() if f.resolved]
    skipped = [nu for nu, f in minima.items() if not f.resolved]
    if len(ok) < 2:
        return Claim(key, claim, source, NOT_ENOUGH,
                     f"resolved minima at {len(ok)} nu value(s)",
                     "resolved phi minima at two or more nu" +
                     (f" (unresolved at nu={', '.join(f'{n:.3g}' for n in skipped)})"
                      if skipped else ""), "")
    parts, verdicts = [], []
    for (n1, f1), (n2, f2) in zip(ok, ok[1:]):
        if value == "gamma":
            d = math.log(f2.gamma_min / f1.gamma_min)
            s = math.hypot(f1.log_gamma_min_err, f2.log_gamma_min_err)
            parts.append(f"Gamma_min {_pm(f1.gamma_min, f1.gamma_min_err, 3)} (nu={n1:.3g}{unit}) -> "
                         f"{_pm(f2.gamma_min, f2.gamma_min_err, 3)} (nu={n2:.3g}{unit})")
        else:
            d = f2.value_min - f1.value_min
            s = math.hypot(f1.value_min_err, f2.value_min_err)
            parts.append(f"phi_min {_pm(f1.value_min, f1.value_min_err)} (nu={n1:.3g}{unit}) -> "
                         f"{_pm(f2.value_min, f2.value_min_err)} (nu={n2:.3g}{unit})")
        z = d / s if s > 0 else math.copysign(math.inf, d)
        parts[-1] += f", {z:+.1f} error bars"
        verdicts.append(SUPPORTED if z > SIGNIFICANT else
                        NOT_SUPPORTED if z < -SIGNIFICANT else NOT_ENOUGH)
    v = _combine(verdicts)
    what = "Gamma_min" if value == "gamma" else "phi_min"
    return Claim(key, claim, source, v, "; ".join(parts),
                 f"smaller errors on {what} (more runs per state, a finer Gamma grid near the "
                 "minima)" if v == NOT_ENOUGH else "",
                 f"each step in nu changes {what} upward by > {SIGNIFICANT:g} combined "
                 "bootstrap errors")


def _delta_minimum(states, source, minima, key, claim, unit):
    rule = (f"local minimum of Delta phi within a factor {SEARCH_FACTOR:g} of Gamma_min, resolved, "
            f"and near "
            f"Gamma_min (|ln ratio| <= max({SIGNIFICANT:g} errors, one grid step))")
    if not minima:
        return _no_data(key, claim, source, f"no {source} data given")
    parts, verdicts, missing = [], [], []
    for nu, idx in _curves(states, source):
        fm = minima[nu]
        if not fm.resolved:
            verdicts.append(NOT_ENOUGH)
            missing.append(f"a resolved phi minimum at nu={nu:.3g}")
            continue
        fd = _fit(states, idx, "phi", "delta", nu=nu,
                  search=(fm.gamma_min / SEARCH_FACTOR, fm.gamma_min * SEARCH_FACTOR))
        if not fd.found:
            verdicts.append(NOT_SUPPORTED)
            parts.append(f"nu={nu:.3g}{unit}: {fd.message} (within a factor {SEARCH_FACTOR:g} of "
                         f"Gamma_min={fm.gamma_min:.3g})")
            continue
        near, d, tol = _near(fd.gamma_min, fd.log_gamma_min_err, fm.gamma_min,
                             fm.log_gamma_min_err, _grid_step(states.table.loc[idx, "gamma"]))
        parts.append(f"nu={nu:.3g}{unit}: Delta phi min {_pm(fd.value_min, fd.value_min_err, 3)} at "
                     f"Gamma={_pm(fd.gamma_min, fd.gamma_min_err, 3)} vs Gamma_min="
                     f"{fm.gamma_min:.3g} (|ln ratio| {d:.2f}, tolerance {tol:.2f})")
        if not fd.resolved:
            verdicts.append(NOT_ENOUGH)
            missing.append(f"more taps or runs near Gamma={fm.gamma_min:.3g} at nu={nu:.3g} "
                           "(Delta phi minimum not resolved)")
        else:
            verdicts.append(SUPPORTED if near else NOT_SUPPORTED)
    v = _combine(verdicts)
    return Claim(key, claim, source, v, "; ".join(parts),
                 "; ".join(missing) if v == NOT_ENOUGH else "", rule)


def _equal_phi_different_trace(states, minima, history):
    key, claim = "equal_phi_different_Sigma", (
        "states of equal phi on both sides of the minimum have different Tr Sigma "
        "(e.g. Gamma 4.9 and 61.5 at nu 0.5)")
    rule = (f"a pair across Gamma_min with |phi difference| < {SIGNIFICANT:g} error bars and "
            f"|Tr Sigma difference| >= {STRICT:g} error bars")
    t = states.table if states is not None else None
    best, parts = None, []
    for nu, idx in _curves(states, "simulation"):
        f = minima.get(nu)
        if f is None or not f.found:
            continue
        lo = [i for i in idx if t.at[i, "gamma"] < f.gamma_min]
        hi = [i for i in idx if t.at[i, "gamma"] > f.gamma_min]
        for i in lo:
            for j in hi:
                zp = abs(t.at[i, "phi"] - t.at[j, "phi"]) / math.hypot(t.at[i, "phi_err"],
                                                                      t.at[j, "phi_err"])
                if zp >= SIGNIFICANT:
                    continue
                zt = abs(t.at[i, "Tr_Sigma"] - t.at[j, "Tr_Sigma"]) / math.hypot(
                    t.at[i, "Tr_Sigma_err"], t.at[j, "Tr_Sigma_err"])
                text = (f"nu={nu:.3g}: Gamma {t.at[i, 'gamma']:.3g} vs {t.at[j, 'gamma']:.3g}, phi "
                        f"{t.at[i, 'phi']:.4f} vs {t.at[j, 'phi']:.4f} ({zp:.1f} err), Tr Sigma "
                        f"{t.at[i, 'Tr_Sigma']:.4g} vs {t.at[j, 'Tr_Sigma']:.4g} ({zt:.1f} err)")
                if best is None or zt > best[0]:
                    best = (zt, text)
    if best is not None:
        parts.append("best pair of the sweep: " + best[1])
    hist_z = None
    for h in history or ():
        if len(h) >= 2 and "Tr_Sigma" in h:
            a, b = h.iloc[0], h.iloc[1]
            zp = abs(a["phi"] - b["phi"]) / math.hypot(a["phi_err"], b["phi_err"])
            zt = abs(a["Tr_Sigma"] - b["Tr_Sigma"]) / math.hypot(a["Tr_Sigma_err"],
                                                                 b["Tr_Sigma_err"])
            parts.append(f"history protocol, Gamma {a['gamma']:.3g} vs {b['gamma']:.3g} at nu="
                         f"{a['nu']:.3g}: phi {a['phi']:.4f} vs {b['phi']:.4f} ({zp:.1f} err), "
                         f"Tr Sigma {a['Tr_Sigma']:.4g} vs {b['Tr_Sigma']:.4g} ({zt:.1f} err)")
            if zp < SIGNIFICANT:
                hist_z = max(hist_z or 0.0, zt)
    zs = [z for z in (best[0] if best else None, hist_z) if z is not None]
    if not zs:
        return Claim(key, claim, "simulation", NOT_ENOUGH, "; ".join(parts),
                     "a pair of simulated states on both sides of the phi minimum with equal "
                     "phi (e.g. the history protocol 4.9 / 61.5 at nu 0.5, or more Gamma values "
                     "above Gamma_min)", rule)
    v = SUPPORTED if max(zs) >= STRICT else NOT_SUPPORTED
    return Claim(key, claim, "simulation", v, "; ".join(parts), "", rule)


def _collapse_verdict(c):
    if c.n_pairs == 0 or not math.isfinite(c.ratio):
        return NOT_ENOUGH
    if c.ratio <= COLLAPSE_MAX:
        return SUPPORTED
    if math.isfinite(c.chi2_per_point) and c.chi2_per_point <= CHI2_NOISE:
        return NOT_ENOUGH
    return NOT_SUPPORTED


def _collapse_text(c):
    if c.n_pairs == 0:
        return c.message
    return (f"D={c.ratio:.2f} (rms difference {c.rms_difference:.3g} over rms variation "
            f"{c.rms_variation:.3g}), chi2/point={c.chi2_per_point:.2g}, {c.n_pairs} pair(s)")


_COLLAPSE_RULE = (f"collapse ratio D <= {COLLAPSE_MAX:g}; if larger but chi2/point <= "
                  f"{CHI2_NOISE:g}, not enough data")


def _master_curves(states):
    key, claim = "Sigma_master_curves", ("the Sigma components (xx, yy, xy) collapse onto "
                                         "master curves of Tr Sigma across nu")
    curves = [(nu, idx) for nu, idx in _curves(states, "simulation") if len(idx) >= 3]
    if len(curves) < 2:
        return _no_data(key, claim, "simulation",
                        "simulated states at two or more nu, three or more Gamma each")
    t = states.table
    parts, verdicts = [], []
    for comp in ("Sigma_xx", "Sigma_yy", "Sigma_xy"):
        cs = [Curve(f"nu={nu:.3g}", t.loc[idx, "Tr_Sigma"].to_numpy(), t.loc[idx, comp].to_numpy(),
                    t.loc[idx, f"{comp}_err"].to_numpy()) for nu, idx in curves]
        c = collapse_metric(cs, log_x=False)
        verdicts.append(_collapse_verdict(c))
        parts.append(f"{comp}: {_collapse_text(c)}")
    v = _combine(verdicts)
    return Claim(key, claim, "simulation", v, "; ".join(parts),
                 "overlapping Tr Sigma ranges at different nu, or smaller error bars"
                 if v == NOT_ENOUGH else "", _COLLAPSE_RULE)


def _trace_fluctuation_minimum(states, minima):
    key, claim = "Delta_TrSigma_minimum", "Delta Tr Sigma has a single minimum, near Gamma_min"
    rule = (f"one significant minimum ({SIGNIFICANT:g}-error-bar zigzag), resolved, near "
            "Gamma_min of phi (|ln ratio| <= max(2 errors, one grid step))")
    curves = _curves(states, "simulation")
    if not curves:
        return _no_data(key, claim, "simulation", "no simulation data given")
    t = states.table
    parts, verdicts, missing = [], [], []
    for nu, idx in curves:
        f = _fit(states, idx, "Tr_Sigma", "delta", nu=nu)
        n_min = count_minima(t.loc[idx, "Tr_Sigma_delta"], t.loc[idx, "Tr_Sigma_delta_err"])
        fm = minima.get(nu)
        if not f.found:
            verdicts.append(NOT_ENOUGH if _TOO_FEW in f.message else NOT_SUPPORTED)
            parts.append(f"nu={nu:.3g}: {f.message}")
            continue
        if n_min >= 2:
            verdicts.append(NOT_SUPPORTED)
            parts.append(f"nu={nu:.3g}: {n_min} separate minima")
            continue
        if fm is None or not fm.resolved:
            verdicts.append(NOT_ENOUGH)
            missing.append(f"a resolved phi minimum at nu={nu:.3g}")
            continue
        near, d, tol = _near(f.gamma_min, f.log_gamma_min_err, fm.gamma_min, fm.log_gamma_min_err,
                             _grid_step(t.loc[idx, "gamma"]))
        parts.append(f"nu={nu:.3g}: min Delta Tr Sigma {_pm(f.value_min, f.value_min_err, 3)} at "
                     f"Gamma={_pm(f.gamma_min, f.gamma_min_err, 3)} vs Gamma_min={fm.gamma_min:.3g}"
                     f" (|ln ratio| {d:.2f}, tolerance {tol:.2f})")
        if n_min == 0 or not f.resolved:
            verdicts.append(NOT_ENOUGH)
            missing.append(f"more taps or runs at nu={nu:.3g} (Delta Tr Sigma minimum not resolved)")
        else:
            verdicts.append(SUPPORTED if near else NOT_SUPPORTED)
    v = _combine(verdicts)
    return Claim(key, claim, "simulation", v, "; ".join(parts),
                 "; ".join(missing) if v == NOT_ENOUGH else "", rule)


def _xx_dominates(states):
    key, claim = "Delta_TrSigma_xx", ("Delta Tr Sigma is dominated by Delta Sigma_xx "
                                      "(about five times Delta Sigma_yy)")
    t = None if states is None else states.table
    if t is None or t.empty or not (t["source"] == "simulation").any():
        return _no_data(key, claim, "simulation", "no simulation data given")
    s = t[t["source"] == "simulation"]
    ratio = (s["Sigma_xx_delta"] / s["Sigma_yy_delta"]).to_numpy()
    ratio = ratio[np.isfinite(ratio)]
    if len(ratio) == 0:
        return _no_data(key, claim, "simulation", "finite Delta Sigma_yy")
    med = float(np.median(ratio))
    v = SUPPORTED if med >= XX_DOMINANCE else NOT_SUPPORTED
    return Claim(key, claim, "simulation", v,
                 f"Delta Sigma_xx / Delta Sigma_yy: median {med:.2f}, range "
                 f"{ratio.min():.2f}-{ratio.max():.2f} over {len(ratio)} states", "",
                 f"median ratio >= {XX_DOMINANCE:g}")


def _shear_sign_change(states, minima):
    key, claim = "shear_sign_change", ("sigma_xy changes sign at a Gamma_shear=0 above "
                                       "Gamma_min, for each nu")
    rule = (f"the first sign change from + to - (the paper's Gamma_shear=0: the walls hold the "
            f"bed up below it and push it down above it) between points {SIGNIFICANT:g} error "
            "bars away from 0; "
            f"ln(Gamma_shear=0 / Gamma_min) > {SIGNIFICANT:g} combined errors (or one grid step). "
            "The sign is read from wall_support, the share of the weight the walls' friction "
            "holds up (> 0: the paper's sigma_xy > 0, the Janssen regime), where the tables "
            "have the wall forces: sigma_xy summed over the whole mirror-symmetric box averages "
            "to zero, and the paper ties its sign to the wall friction; sigma_xy otherwise")
    curves = _curves(states, "simulation")
    if not curves:
        return _no_data(key, claim, "simulation", "no simulation data given")
    t = states.table
    parts, verdicts, missing = [], [], []
    for nu, idx in curves:
        q = "wall_support"
        if q not in t or not np.isfinite(t.loc[idx, q].to_numpy(float)).all():
            q = "sigma_xy"
        boot = None
        if states.boot is not None and (q, "mean") in states.boot:
            boot = states.boot[(q, "mean")][:, idx]
        zc = zero_crossing(t.loc[idx, "gamma"], t.loc[idx, q], t.loc[idx, f"{q}_err"], boot,
                           direction=-1)
        if not zc.found:
            if zc.message.startswith("within"):
                verdicts.append(NOT_ENOUGH)
                missing.append(f"smaller errors on {q} at nu={nu:.3g}")
            else:
                verdicts.append(NOT_SUPPORTED)
            parts.append(f"nu={nu:.3g}: {q} {zc.message}")
            continue
        fm = minima.get(nu)
        if fm is None or not fm.resolved:
            verdicts.append(NOT_ENOUGH)
            missing.append(f"a resolved phi minimum at nu={nu:.3g}")
            parts.append(f"nu={nu:.3g}: {q} + to - at Gamma={zc.gamma_zero:.3g}")
            continue
        d = math.log(zc.gamma_zero / fm.gamma_min)
        e = math.hypot(zc.log_gamma_zero_err, fm.log_gamma_min_err)
        tol = SIGNIFICANT * e if math.isfinite(e) else _grid_step(t.loc[idx, "gamma"])
        parts.append(f"nu={nu:.3g}: {q} + to - at Gamma_shear=0={zc.gamma_zero:.3g} vs Gamma_min="
                     f"{fm.gamma_min:.3g} (ln ratio {d:+.2f}, tolerance {tol:.2f})")
        verdicts.append(SUPPORTED if d > tol else NOT_SUPPORTED if d < -tol else NOT_ENOUGH)
        if verdicts[-1] == NOT_ENOUGH:
            missing.append(f"a finer Gamma grid around Gamma_min at nu={nu:.3g}")
    v = _combine(verdicts)
    return Claim(key, claim, "simulation", v, "; ".join(parts),
                 "; ".join(missing) if v == NOT_ENOUGH else "", rule)


def rescaled_curves(states, source, minima, unit=""):
    """Curves phi/phi_min vs Gamma/Gamma_min for each nu whose minimum is resolved.

    Parameters
    ----------
    states : States
    source : str
    minima : dict
        nu -> MinimumFit of phi.
    unit : str
        Unit of nu for the labels.

    Returns
    -------
    list of Curve
    """
    out = []
    t = states.table if states is not None else None
    for nu, idx in _curves(states, source):
        f = minima.get(nu)
        if f is None or not f.resolved:
            continue
        x, y, e = rescale(t.loc[idx, "gamma"], t.loc[idx, "phi"], t.loc[idx, "phi_err"], f)
        out.append(Curve(f"{source}, nu = {nu:.3g}{unit}", x, y, e, source))
    return out


def _rescaled_collapse(sim_curves, exp_curves):
    key, claim = "rescaled_collapse", ("rescaled curves phi/phi_min vs Gamma/Gamma_min of "
                                       "experiment and simulation collapse")
    if not sim_curves or not exp_curves:
        what = []
        if not sim_curves:
            what.append("a simulated nu with a resolved phi minimum")
        if not exp_curves:
            what.append("an experimental nu with a resolved phi minimum")
        return _no_data(key, claim, "experiment + simulation", " and ".join(what))
    curves = list(exp_curves) + list(sim_curves)
    pairs = [(i, len(exp_curves) + j) for i in range(len(exp_curves))
             for j in range(len(sim_curves))]
    c = collapse_metric(curves, pairs=pairs)
    v = _collapse_verdict(c)
    return Claim(key, claim, "experiment + simulation", v, _collapse_text(c),
                 "overlapping Gamma/Gamma_min ranges or smaller error bars"
                 if v == NOT_ENOUGH else "", _COLLAPSE_RULE)


def _history_recovered(history):
    key, claim = "history_recovered", ("after the high-Gamma segment the low-Gamma steady state "
                                       "is recovered (same phi and Tr Sigma)")
    rule = f"first and last segment differ by < {STRICT:g} error bars in phi and Tr Sigma"
    # The longest protocol run is the strongest test (a full-length run beside a shortened one).
    for h in sorted(history or (), key=lambda h: h["last_tap"].max() - h["first_tap"].min(),
                    reverse=True):
        if len(h) >= 3 and abs(h.iloc[0]["gamma"] - h.iloc[-1]["gamma"]) < 1e-9 and \
                "Tr_Sigma" in h:
            a, b = h.iloc[0], h.iloc[-1]
            zs = {q: abs(a[q] - b[q]) / math.hypot(a[f"{q}_err"], b[f"{q}_err"])
                  for q in ("phi", "Tr_Sigma")}
            v = SUPPORTED if max(zs.values()) < STRICT else NOT_SUPPORTED
            ev = (f"Gamma={a['gamma']:.3g}, nu={a['nu']:.3g}: phi {_pm(a['phi'], a['phi_err'])} "
                  f"-> {_pm(b['phi'], b['phi_err'])} ({zs['phi']:.1f} err); Tr Sigma "
                  f"{_pm(a['Tr_Sigma'], a['Tr_Sigma_err'])} -> "
                  f"{_pm(b['Tr_Sigma'], b['Tr_Sigma_err'])} ({zs['Tr_Sigma']:.1f} err)")
            return Claim(key, claim, "simulation", v, ev, "", rule)
    return _no_data(key, claim, "simulation",
                    "a simulated protocol run low Gamma -> high Gamma -> the same low Gamma "
                    "(e.g. 200 taps at 4.9, 800 at 61.5, 200 at 4.9, nu 0.5)")


def evaluate_claims(sim=None, exp=None, history=(), sim_minima=None, exp_minima=None):
    """Check each of the paper's claims on the data at hand.

    Parameters
    ----------
    sim, exp : States or None
        Simulated and experimental steady states (either may be missing).
    history : sequence of pandas.DataFrame
        `history_segments` of each protocol run.
    sim_minima, exp_minima : dict, optional
        nu -> MinimumFit of phi; computed from the states when not given.

    Returns
    -------
    tuple of Claim
    """
    if sim_minima is None:
        sim_minima = curve_minima(sim, "simulation") if sim is not None else {}
    if exp_minima is None:
        exp_minima = curve_minima(exp, "experiment") if exp is not None else {}
    su, eu = " sqrt(g/d)", " Hz"
    c_min = "phi(Gamma) has a minimum phi_min at Gamma_min for each nu"
    c_grow = "Gamma_min grows with nu"
    c_deep = "the minimum is deeper (lower phi_min) at lower nu"
    c_dphi = "Delta phi has a minimum near Gamma_min"
    claims = [
        _minimum_exists(sim_minima, "simulation", "phi_minimum", c_min, su),
        _minimum_exists(exp_minima, "experiment", "phi_minimum", c_min, eu),
        _ordered(sim_minima, "simulation", "Gamma_min_grows", c_grow, su, "gamma"),
        _ordered(exp_minima, "experiment", "Gamma_min_grows", c_grow, eu, "gamma"),
        _ordered(sim_minima, "simulation", "deeper_at_low_nu", c_deep, su, "phi"),
        _ordered(exp_minima, "experiment", "deeper_at_low_nu", c_deep, eu, "phi"),
        _delta_minimum(sim, "simulation", sim_minima, "Delta_phi_minimum", c_dphi, su),
        _delta_minimum(exp, "experiment", exp_minima, "Delta_phi_minimum", c_dphi, eu),
    ]
    if sim is not None:
        claims += [
            _equal_phi_different_trace(sim, sim_minima, history),
            _master_curves(sim),
            _trace_fluctuation_minimum(sim, sim_minima),
            _xx_dominates(sim),
            _shear_sign_change(sim, sim_minima),
        ]
    else:
        for key, text in (("equal_phi_different_Sigma", "states of equal phi on both sides of "
                           "the minimum have different Tr Sigma"),
                          ("Sigma_master_curves", "the Sigma components collapse onto master "
                           "curves of Tr Sigma across nu"),
                          ("Delta_TrSigma_minimum", "Delta Tr Sigma has a single minimum, near "
                           "Gamma_min"),
                          ("Delta_TrSigma_xx", "Delta Tr Sigma is dominated by Delta Sigma_xx"),
                          ("shear_sign_change", "sigma_xy changes sign at a Gamma_shear=0 above "
                           "Gamma_min")):
            claims.append(_no_data(key, text, "simulation",
                                   "simulation data (Sigma is not measured in the experiment)"))
    claims.append(_rescaled_collapse(rescaled_curves(sim, "simulation", sim_minima, su),
                                     rescaled_curves(exp, "experiment", exp_minima, eu)))
    claims.append(_history_recovered(history))
    return tuple(claims)
