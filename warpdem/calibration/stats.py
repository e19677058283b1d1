"""Statistics of the calibration loop (numpy only): the χ² tail probability, weighted least squares,
the error summaries of a report, and what a residual follows.

All residuals here are *whitened*: (measured − simulated) / u with u the combined standard
uncertainty of that point (measurement and simulation noise), so χ² = Σ r² where the points' errors are independent
(the loop's own χ² also holds the part its replicate beds share, warpdem.calibration.loop._Problem).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

__all__ = ["chi2_sf", "least_squares", "errors", "residual_structure", "consistent_with_noise", "noise_model",
           "bed_offsets", "common_offset_sd"]


def _gamma_q(a: float, x: float) -> float:
    """Regularised upper incomplete gamma function Q(a, x) = Γ(a, x) / Γ(a) (a > 0, x ≥ 0)."""
    if x <= 0.0:
        return 1.0
    log_prefix = -x + a * math.log(x) - math.lgamma(a)
    if x < a + 1.0:  # the series of P(a, x)
        term = total = 1.0 / a
        n = a
        for _ in range(10000):
            n += 1.0
            term *= x / n
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return max(0.0, 1.0 - total * math.exp(log_prefix))
    # Lentz's continued fraction of Q(a, x)
    tiny = 1e-300
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    h = d
    for i in range(1, 10000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return min(1.0, math.exp(log_prefix) * h)


def chi2_sf(chi2: float, dof: int) -> float:
    """P(X ≥ chi2) for X ~ χ² with ``dof`` degrees of freedom (the p-value of a χ² test)."""
    if dof <= 0:
        return math.nan
    return _gamma_q(0.5 * dof, 0.5 * max(float(chi2), 0.0))


def consistent_with_noise(chi2: float, dof: int, *, alpha: float = 0.01) -> bool:
    """Whether χ² with ``dof`` degrees of freedom is consistent with noise at significance ``alpha``."""
    return dof > 0 and chi2_sf(chi2, dof) >= alpha


def _one_sign(values: np.ndarray) -> bool:
    """Whether every value is of one sign (a force's relative noise or offset means something only then)."""
    return bool(np.all(values > 0) or np.all(values < 0))


def noise_model(mean: np.ndarray, var: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The variance of one run that each condition's replicate variance is shrunk toward, from every condition
    at once, per quantity: either one relative sd for all conditions (var_c = b² mean_c²) or one absolute sd
    (var_c = a², the pooled variance), whichever the replicate variances make the more likely (Gaussian
    replicates: each s_c² a scaled χ²; each model's parameter is its maximum-likelihood value, unbiased under it).
    A DEM force's realisation noise grows with the force (the CI blade, 22 run sets x 8 conditions: sd ∝
    |mean|^1.00 for draught and vertical force, tools/BENCHMARKS.md 2026-12-24): a pooled variance understates it
    where the forces are largest, where the data weigh most; a quantity whose means are not all of one sign (a side
    force) keeps the pooled variance. A two-parameter fit (a² + b² mean²) was tried: with 3 replicates of 8
    conditions its bounds (a, b ≥ 0) biased the small forces' variance up by 1.4-2 x on data made with b alone.

    Args:
        mean: (C, Q) replicate means [quantity unit].  var: (C, Q) replicate variances [unit²] (NaN: left out).

    Returns:
        (target, a, b): target (C, Q) [unit²]; a (Q,) [unit] (0 where relative); b (Q,) [-] (0 where absolute).
    """
    mean = np.asarray(mean, float)
    var = np.asarray(var, float)
    target = np.empty_like(var)
    a = np.zeros(var.shape[1])
    b = np.zeros(var.shape[1])
    for q in range(var.shape[1]):
        ok = np.isfinite(var[:, q]) & np.isfinite(mean[:, q])
        s2, m2 = var[ok, q], mean[ok, q] ** 2
        pooled = float(s2.mean()) if len(s2) else math.nan
        a[q] = math.sqrt(pooled) if pooled >= 0 else math.nan
        target[:, q] = pooled
        if len(s2) < 3 or not pooled > 0 or not _one_sign(mean[ok, q]) or not np.all(s2 > 0):
            continue
        rel = float(np.mean(s2 / m2))
        ll_rel = -float(np.sum(np.log(rel * m2) + s2 / (rel * m2)))
        ll_abs = -float(np.sum(np.log(pooled) + s2 / pooled))
        if ll_rel > ll_abs:
            a[q], b[q] = 0.0, math.sqrt(rel)
            target[:, q] = rel * mean[:, q] ** 2
    return target, a, b


def bed_offsets(run_sets: list) -> tuple[np.ndarray, np.ndarray]:
    """How much each replicate bed runs above or below the others at every condition alike: per run set (C, R, Q:
    conditions, the same R replicate beds in every set, quantities) each bed's relative deviation from the set's
    replicate mean, averaged over the conditions, then over the sets; and the sd of those offsets over the beds
    (ddof 1) [-]. A bed's deviation shared by every condition is noise that a χ² taking the conditions' errors as
    independent does not see (the loop's does: :func:`common_offset_sd`, warpdem.calibration.loop._Problem): on the
    CI blade (22 run sets of the calibration tests, 8
    conditions, beds 1-3) bed 1 ran lowest in every set, draught offsets −5.8 / +2.8 / +3.0 % (sd over the sets
    2.3-3.2 %, what independent errors give), tools/BENCHMARKS.md 2026-12-24. NaN for a quantity whose means are not
    all of one sign in a set; empty where fewer than 2 beds or no set."""
    with warnings.catch_warnings():  # an all-NaN quantity (a side force) gives NaN, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        return _bed_offsets(run_sets)


def _bed_offsets(run_sets: list) -> tuple[np.ndarray, np.ndarray]:
    per_set = []
    for values in run_sets:
        v = np.asarray(values, float)
        if v.ndim != 3 or v.shape[1] < 2:
            continue
        mean = v.mean(axis=1, keepdims=True)
        # relative deviations mean something only where a quantity's means are all of one sign (not a side force
        # about zero): elsewhere NaN
        one_sign = np.array([_one_sign(mean[..., q]) for q in range(v.shape[2])])
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(one_sign[None, None, :], v / mean - 1.0, np.nan)
        per_set.append(np.nanmean(rel, axis=0))  # (R, Q)
    if not per_set:
        return np.full((0, 0), np.nan), np.full(0, np.nan)
    offsets = np.nanmean(np.stack(per_set), axis=0)
    return offsets, offsets.std(axis=0, ddof=1)


def common_offset_sd(run_sets: list) -> np.ndarray:
    """The sd of a bed's common offset [-] per quantity (how far one replicate bed runs above or below the ensemble at
    every condition alike, relative): the sd over the beds of :func:`bed_offsets`, less what the runs' independent
    errors give it. A bed's offset in one set is the mean over C conditions of its relative deviations from the set's
    replicate mean; averaged over S sets, the sample variance of the R offsets (ddof 1) is σ_off² + σ_e²/(C S), with
    σ_e² one run's independent relative variance. One run's relative variance over the beds at a condition, v, holds
    both, σ_off² + σ_e²; so σ_off² = (s² − v̄/(C S)) / (1 − 1/(C S)), floored at 0 (v̄ the mean of v over the cells
    :func:`bed_offsets` uses: sets where the quantity's means are all of one sign). NaN where :func:`bed_offsets`
    gives NaN; empty where it gives none."""
    offsets, sd = bed_offsets(run_sets)
    if not sd.size:
        return sd
    out = np.full(sd.shape, np.nan)
    for q in range(sd.shape[0]):
        rel_var = []
        for values in run_sets:
            v = np.asarray(values, float)
            if v.ndim != 3 or v.shape[1] < 2:
                continue
            mean = v[..., q].mean(axis=1)
            if not _one_sign(mean):  # as bed_offsets: a relative deviation means something only there
                continue
            rel_var.extend((v[..., q].var(axis=1, ddof=1) / mean**2).tolist())  # one run's, per condition
        rel_var = np.asarray(rel_var, float)
        rel_var = rel_var[np.isfinite(rel_var)]
        if not math.isfinite(sd[q]) or not len(rel_var):
            continue
        cells = len(rel_var)  # C S: the conditions of every set the offsets were averaged over
        out[q] = math.sqrt(max(sd[q] ** 2 - rel_var.mean() / cells, 0.0) / (1.0 - 1.0 / cells)) if cells > 1 else 0.0
    return out


def least_squares(jacobian: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The linear step δ minimising |residual − J δ|² and the residual left (both whitened)."""
    if jacobian.size == 0:
        return np.zeros(0), residual.copy()
    delta, *_ = np.linalg.lstsq(jacobian, residual, rcond=None)
    return delta, residual - jacobian @ delta


def errors(measured: np.ndarray, simulated: np.ndarray, u: np.ndarray, quantities: list, *, parameters: int = 0,
           chi2: dict | None = None) -> dict:
    """Per quantity: MAPE [%], RMSE and bias [quantity's unit], χ²/dof, and the points it is over.

    ``measured``, ``simulated``, ``u``: (rows, quantities); NaN measured values are skipped.
    ``parameters``: fitted parameters, shared out over the quantities by their share of the points.
    ``chi2``: quantity -> its χ² where the points' errors are correlated (the loop's common offset); else Σ (d/u)².
    """
    out = {}
    total = int(np.isfinite(measured).sum())
    for j, q in enumerate(quantities):
        ok = np.isfinite(measured[:, j]) & np.isfinite(simulated[:, j])
        if not ok.any():
            continue
        m, s, w = measured[ok, j], simulated[ok, j], u[ok, j]
        diff = s - m
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.abs(diff) / np.abs(m)
        chi2_q = float(chi2[q]) if chi2 and q in chi2 else float(np.sum((diff / w) ** 2))
        dof = ok.sum() - parameters * ok.sum() / max(total, 1)
        out[q] = {"mape_pct": float(100.0 * np.mean(rel[np.isfinite(rel)])) if np.isfinite(rel).any() else None,
                  "rmse": float(np.sqrt(np.mean(diff**2))), "bias": float(np.mean(diff)),
                  "chi2_per_dof": float(chi2_q / dof) if dof > 0 else None, "chi2": chi2_q, "points": int(ok.sum())}
    return out


def residual_structure(residual: np.ndarray, conditions: list, factors: list, quantities: list) -> list[dict]:
    """What a whitened residual (rows, quantities) follows: per quantity and factor with two or more
    levels, the share of its scatter about the mean that a straight line in that factor explains (R²)
    and the slope's sign, strongest first (weighted by the quantity's residual energy); then per quantity
    its mean offset (``r2`` = mean² / mean square, with its t value)."""
    out = []
    for j, q in enumerate(quantities):
        r = residual[:, j]
        ok = np.isfinite(r)
        if ok.sum() < 3:
            continue
        rr = r[ok]
        mean = float(rr.mean())
        t = mean / (rr.std(ddof=1) / math.sqrt(len(rr))) if rr.std(ddof=1) > 0 else math.inf
        out.append({"quantity": q, "follows": "offset", "mean_residual": mean, "t": float(t),
                    "r2": float(mean**2 / np.mean(rr**2)) if np.mean(rr**2) > 0 else 0.0})
        for f in factors:
            x = np.array([float(c[f]) if isinstance(c.get(f), (int, float)) else math.nan for c in conditions])[ok]
            if not np.isfinite(x).all() or len(np.unique(x)) < 2:
                continue
            xc, rc = x - x.mean(), rr - rr.mean()
            denom = float(np.sum(xc**2) * np.sum(rc**2))
            r2 = float(np.sum(xc * rc) ** 2 / denom) if denom > 0 else 0.0
            out.append({"quantity": q, "follows": f, "r2": r2, "slope_sign": int(np.sign(np.sum(xc * rc))),
                        "mean_residual": mean})
    # factors first (the straight line a factor explains of the scatter about the mean), weighted by the
    # quantity's residual energy; then the offsets
    energy = {q: float(np.nanmean(residual[:, j] ** 2)) for j, q in enumerate(quantities)}
    out.sort(key=lambda e: (e["follows"] == "offset", -e["r2"] * energy[e["quantity"]]))
    return out
