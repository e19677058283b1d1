"""The calibration loop: measured data → residual → the effect the model lacks → add it → refit →
error before and after; honest when nothing explains the residual or two effects cannot be told apart.

::

    from warpdem import calibrate
    report = calibrate("data.csv", "scenes/blade.usda", "out/cal", effects="all", free=("soil.friction",))
    report.verdict, report.chosen_effect, report.parameters

The procedure (deterministic; docs/calibration.md gives the reasoning and the formulas):

1. **Noise.** Every condition is simulated at R replicates (beds settled from other seeds, or the tool
   shifted sideways on a file bed, :func:`~warpdem.calibration.runs.replicate_settings`). The simulation's noise of a
   point is the replicate variance, shrunk half-way to its quantity's noise model over the conditions
   (s² = ½(s_c² + t_c), t_c = b² ȳ_c², one relative sd, or the pooled variance, whichever the replicate variances
   make the more likely: a DEM force's noise grows with the force, :func:`~warpdem.calibration.stats.noise_model`);
   a measured point's standard uncertainty is u = √(u_meas² + s²/R). Residuals are whitened, r = (measured −
   simulated)/u, and χ² = Σ r², the conditions' errors taken as independent. A replicate bed also runs above or
   below the others at every condition alike: the sd of that common offset, measured over the baseline's and the
   library's run sets (:func:`~warpdem.calibration.stats.common_offset_sd`, the independent errors' share taken
   out), over √R is the relative error κ that the mean of R beds carries into every prediction alike, part of s²/R.
   It is reported always; with ``common_offset`` (off by default: measured worse on the CI blade's data,
   docs/calibration.md) a quantity's residuals have the covariance Σ = diag(u² − c²) + c cᵀ, c = κ p (p the
   prediction), and χ² = rᵀ Σ⁻¹ r (:class:`_Problem`); the library's levels run before the free parameters' steps,
   so that every model's χ² can have it (the outlier recheck and the residual's structure read single points: u).
2. **Baseline.** The scene as given ("before"); with free base parameters (``free``), their linear
   sensitivities (one finite-difference run set each) and Gauss–Newton steps on real run sets, the Jacobian
   updated by each step's secant (Broyden), until a further step promises little (``_free_null_model``: the
   "null model"). If the null model's χ² is consistent with noise (p ≥ ``alpha``) the verdict is
   ``nothing_to_add``.
3. **Attribution.** Every candidate of the effect library (:mod:`warpdem.calibration.effects`) is
   simulated with the effect on at two levels at least (effects are not linear). Its response between
   the levels is interpolated piecewise-linearly; with the free parameters' linear response projected
   out (refitted for every value), its best value explains part of the residual: ranked by ΔBIC =
   χ²_k − χ²_null + ln N over all measured quantities at once, with the explained fraction
   (χ²_null − χ²_k)/(χ²_null − dof) and the leave-one-condition-out error.
4. **Fit and select.** The leading candidates (``fit_top``, and any within ``bic_margin`` of the best) are
   fitted with real runs: the interpolated optimum is simulated, added to the interpolation, and the optimum
   found again, until it lands on a simulated value inside the optimum's interval (``max_evaluations``). Runs
   at nearby values scatter (DEM trajectories part), so once the fit's runs and the values either side of them
   scatter about a quadratic in the parameter by at most :data:`SMOOTH_SCATTER` (χ²/dof in their replicate
   noise), that quadratic stands for the response there (:meth:`_Response.smooth`): a piecewise-linear
   interpolation through scattered points has local slopes steeper than the response's, and its interval was
   too narrow; the interval is read with the simulation noise scaled by the scatter (where above 1). Past a
   run set the physics refuses, the next try is at most half way from the last value that ran to the refused
   one (the limit bracketed; refusals count apart from ``max_evaluations``); an optimum pinned on the outermost
   simulated value, the plausible range going on, is first simulated past. An effect is accepted when its real
   ΔBIC against the null model is below
   −``bic_margin`` (strong evidence), its leave-one-condition-out error is below ``loo_ratio`` × the
   null model's, and its value is inside its plausible range and not at a bound. Of the accepted ones, the
   lowest BIC is adopted, unless others are within ``bic_margin`` of it (no strong evidence between them):
   then the one of those with the smallest leave-one-condition-out error (:func:`_select`). A second effect
   may follow on the same terms, against the model with the first.
5. **Honesty.** ``unexplained`` when the final model's χ² is still not consistent with noise, with what
   the residual follows (:func:`~warpdem.calibration.stats.residual_structure`). Candidates whose fitted
   predictions differ from the chosen one's by less than ``separation`` combined standard uncertainties
   over the design, or whose BIC is within ``bic_margin`` of it (no strong evidence either way), or whose fit
   is consistent with noise too while its pattern over the design is nearly parallel to the chosen one's
   (:data:`PARALLEL_COSINE`: the data reject neither, and the two explain the same shape), are
   ``indistinguishable``: named, with the
   measurement that would separate them (the simulated quantity, not measured here, whose predictions
   differ most; and the library's lab test). Where one effect was added within the noise, it is refitted
   nearer the scene's own value with each other candidate on top (interpolated): a pair whose BIC is not strongly
   worse, the added effect's value materially outside its own interval, is then searched with real runs (the
   other effect fitted on top of the added one held there, and half way nearer its scene value while a pair
   fits: the two effects' patterns need not add) and reported (``combinations``) where a pair's real runs fit as
   well: the data cannot tell one effect from two, and the one's value holds only if it acts alone.
6. **Cost.** Baseline, replicates and sensitivity levels depend only on the scene, the design and the
   library: they are cached (:class:`~warpdem.calibration.runs.RunCache`) and reused across data sets.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from ..lab.conditions import is_lab_path
from ..scene.paths import get_parameter
from ..scene.tree import Scene
from . import stats
from .effects import Effect, select, settings_of
from .measured import QUANTITIES, MeasuredData, is_lab_data, read_measured
from .runs import RunCache, RunFailed, replicate_settings

__all__ = ["calibrate", "Calibration", "CalibrationError"]


OUTLIER_SIGMA = 3.0
"""A measured point the baseline misses by this many combined uncertainties or more has its condition run on as
many beds again before the residual is believed (``recheck_outliers``): three replicates can agree by chance where
a force is intermittent (LIGGGHTS-made data of the CI blade: 4.31, 4.82, 4.90 N on warpdem's beds 1-3, 10.98, 7.01,
4.03 N on its beds 11-13, the same condition; docs/calibration.md, "Cross-code data")."""

OUTLIER_SHARE = 0.25
"""The recheck (:data:`OUTLIER_SIGMA`) is for a few points that carry the residual alone: at most this share of the
fitted conditions, the others consistent with noise. More, or the others off too, is a residual over the design (an
effect the model lacks moves every condition), not rechecked (on the CI blade's rate data 7 of 8 conditions were
flagged by the baseline, and the one left fitted)."""

CONSISTENT_DEVIANCE = 4.0
"""Where the verdict is ``nothing_to_add``: a candidate's value counts as consistent with the data while the
deviance of the model with it stays within this of the model as given (the free parameters refitted at each value;
about two standard uncertainties of one parameter). The values so consistent are what the data leave open, not
what they rule out (:func:`_consistent_ranges`)."""

PARALLEL_COSINE = 0.9
"""Two fitted effects both consistent with noise whose patterns over the design (each model's change from the model
without them, in standard uncertainties) have at least this cosine are called indistinguishable whatever their BIC:
the data reject neither, and a BIC difference between two fits within the noise is the noise's own (on the CI
blade data made with a rate effect, rolling resistance fitted to chi2 9.0 and the true rate to 23.3, both for 15
dof, patterns at cosine 0.95: 2026-12-22)."""


COMBINATION_SHIFT = 0.1
"""A pair (``combinations``) is reported only where it moves the added effect by at least this share of its change
from the scene's own value, and by at least its interval's whole width (about two standard uncertainties): less is
the ordinary correlation of two parameters, not another explanation (on the CI blade's engine-made single-effect
data the pairs moved rolling resistance and cohesion by 8 %, 2026-12-25)."""

COMBINATION_GRID = 11
"""Values of the added effect, from the scene's own to its fitted value, at which every other candidate is fitted on
top of it (interpolated, no runs) to find two effects that explain the data as well as the one (:func:`calibrate`,
``combinations``)."""


COMBINATION_PAIRS = 2
"""Pairs :func:`calibrate` searches with real runs at most (``combinations``), in :func:`calibrate`'s
``fitting_as_well`` order (those the interpolation passes, the larger shift first; then the closest): on
LIGGGHTS-made soil-friction data four other candidates explained the data by themselves, and their four
searches (25 run sets) took 327 s of the loop's 471 s (2026-12-25); the rest are named in a note."""

COMBINATION_LEVELS = 3
"""Values of the added effect at which :func:`calibrate` runs each pair it finds (``combinations``; its
``combination_levels``): the interpolated pair's, then half way nearer the scene's value while a pair still fits
(down to :data:`COMBINATION_SHIFT` of its change: below, the pair is the other effect alone),
the other effect run at its interpolated value there and, where that misses (the effects interact: their patterns
do not add), fitted with real runs."""


SMOOTH_SCATTER = 4.0
"""The most scatter of a fit's runs about a quadratic in its parameter (χ²/dof, each point in the variance of its
replicate mean) for the quadratic to stand for the response between them (:meth:`_Response.smooth`); more, and the
response there has structure a quadratic misses (or the runs are far more precise than the quadratic): the runs
are interpolated piecewise-linearly. Measured on the CI blade's runs (2026-12-23, tools/BENCHMARKS.md): a fit's
runs scatter about a quadratic by 0.75 (cohesion, 12 values), 1.04 (soil friction, 6) and 1.82 (rolling
resistance, 5) of their replicate noise; an analytic response known to 0.1 % misses a quadratic by orders of
magnitude more unless it is one."""


class CalibrationError(ValueError):
    """A calibration that cannot start (bad options), named with what to do."""


@dataclasses.dataclass
class Calibration:
    """What the loop found (the content of report.json; see :func:`calibrate`)."""

    verdict: str
    chosen_effect: str | None
    effects_added: list
    parameters: dict
    ranking: list
    indistinguishable: list
    before: dict
    after: dict
    heldout: dict
    cross_validated: dict
    noise: dict
    residual_structure: list
    runs: int
    runs_made: int
    wall_s: float
    dem_wall_s: float
    notes: list
    design: dict
    folder: Path | None = None
    calibrated_scene: object = None
    tables: dict = dataclasses.field(default_factory=dict)
    mohr_coulomb: dict = dataclasses.field(default_factory=dict)  # lab data: the first test's summary (shear first)
    consistent_ranges: list = dataclasses.field(default_factory=list)
    mohr_coulomb_tests: list = dataclasses.field(default_factory=list)  # every lab test's summary in the data
    combinations: list = dataclasses.field(default_factory=list)  # two effects that fit as well as the one added

    def as_dict(self) -> dict:
        out = {k: v for k, v in dataclasses.asdict(self).items() if k not in ("calibrated_scene", "tables", "folder")}
        out["folder"] = str(self.folder) if self.folder else None
        return out


# --------------------------------------------------------------------------------------------
# the response of one candidate: simulated points, interpolated between them


@dataclasses.dataclass
class _Response:
    """Simulated means and noise variances (conditions, quantities) of a model family against one
    parameter, at δ = 0 of the free parameters (real runs made at δ ≠ 0 are stored less their linear
    free response)."""

    effect: Effect | None
    points: dict  # value -> ((C, Q) mean at delta = 0, (C, Q) simulation variance of one run)
    real: dict  # value -> ((C, Q) real mean as run, (C, Q) variance, delta, settings)
    levels_real: bool = True  # the points are runs of this very model (not shifted onto another model)
    bounds: tuple | None = None  # the searched range: the effect's plausible range, less values whose runs failed
    refused: tuple = (None, None)  # the nearest values below / above the scene's own whose runs were refused
    replicates: int = 0  # runs a point's mean is made of (its variance is var / replicates); 0: never smoothed
    _smoothed: tuple = (None, None)  # (the points it was fitted to, the _Smooth or None)

    def values(self) -> list:
        return sorted(self.points)

    def smooth(self) -> _Smooth | None:
        """The quadratic in the parameter that stands for the response about the fit's real runs, or None.

        The window: the values from the one below the fit's least real run to the one above its greatest (else the
        real runs' own span), at least 4 values; per (condition, quantity) a least-squares quadratic through their
        means, each point weighted by the variance of its replicate mean (var/R averaged over the window's values).
        Adopted where the scatter about it, χ²/dof over every fitted cell, is at most :data:`SMOOTH_SCATTER`."""
        key = (tuple(sorted(self.points)), tuple(sorted(self.real)))
        if self._smoothed[0] != key:
            self._smoothed = (key, self._fit_smooth())
        return self._smoothed[1]

    def _fit_smooth(self) -> _Smooth | None:
        real = [x for x in self.real if x in self.points]
        if self.replicates < 2 or len(real) < 2:
            return None
        xs = self.values()
        first, last = xs.index(min(real)), xs.index(max(real))
        for a, b in ((max(first - 1, 0), min(last + 1, len(xs) - 1)), (first, last)):
            window = np.array(xs[a:b + 1])
            if len(window) < 4:
                continue
            means = np.stack([self.points[x][0] for x in window])  # (n, C, Q)
            var = np.stack([self.points[x][1] for x in window]).mean(axis=0) / self.replicates  # (C, Q) of a mean
            cells = np.all(np.isfinite(means), axis=0) & (var > 0.0)
            if not cells.any():
                continue
            centre, span = float(window.mean()), float(window[-1] - window[0])
            basis = np.vander((window - centre) / span, 3)  # (n, 3): t², t, 1
            flat = means[:, cells]
            coefficients = np.linalg.lstsq(basis, flat, rcond=None)[0]  # (3, cells)
            scatter = float(np.sum((flat - basis @ coefficients) ** 2 / var[cells])
                            / (cells.sum() * (len(window) - 3)))
            if scatter <= SMOOTH_SCATTER:
                full = np.full((3,) + means.shape[1:], np.nan)
                full[:, cells] = coefficients
                return _Smooth(float(window[0]), float(window[-1]), centre, span, full, scatter, len(window))
        return None

    def at(self, theta: float, scaled: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance at ``theta``: the quadratic of :meth:`smooth` inside its window (its variance, with
        ``scaled``, times the scatter where that is above 1), else piecewise-linear between the simulated values,
        linear beyond."""
        mean, var = self._interpolated(theta)
        smooth = self.smooth()
        if smooth is not None and smooth.low <= theta <= smooth.high:
            t = (theta - smooth.centre) / smooth.span
            fitted = (smooth.coefficients[0] * t + smooth.coefficients[1]) * t + smooth.coefficients[2]
            mean = np.where(np.isfinite(fitted), fitted, mean)
            if scaled:
                var = var * max(smooth.scatter, 1.0)
        return mean, var

    def _interpolated(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        xs = self.values()
        if len(xs) == 1:
            return self.points[xs[0]]
        if theta <= xs[0]:
            i = 0
        elif theta >= xs[-1]:
            i = len(xs) - 2
        else:
            i = int(np.searchsorted(xs, theta) - 1)
        t = (theta - xs[i]) / (xs[i + 1] - xs[i])
        (m0, v0), (m1, v1) = self.points[xs[i]], self.points[xs[i + 1]]
        return m0 + t * (m1 - m0), np.maximum(v0 + t * (v1 - v0), 0.0)


@dataclasses.dataclass
class _Smooth:
    """A quadratic response over [low, high] [unit of the parameter]: mean = (a t + b) t + c with t = (θ − centre) /
    span, coefficients (3, C, Q) (NaN where a cell is not fitted); its scatter (χ²/dof) over ``values`` points."""

    low: float
    high: float
    centre: float
    span: float
    coefficients: np.ndarray
    scatter: float
    values: int


@dataclasses.dataclass
class _Fit:
    value: float
    delta: np.ndarray
    chi2: float
    deviance: float
    predicted: np.ndarray  # (C, Q)
    variance: np.ndarray  # (C, Q)


class _Problem:
    """The least-squares problem over the fitted rows: measured y with standard uncertainty sd, R replicates a
    simulated mean, the free parameters' Jacobian J (C, Q, P) [quantity unit per parameter unit]. A model's
    prediction comes with its own simulation variance (one run's, over the R replicate beds), so a point's standard
    uncertainty is u² = sd² + var/R. Part of var/R is shared by every condition: the replicate beds' mean runs above
    or below the ensemble at every condition alike, by ``common`` (Q,) [-] (the relative sd of that offset of the
    mean, :func:`~warpdem.calibration.stats.common_offset_sd` over √R). So a quantity's residuals over the fitted
    conditions have the covariance Σ = diag(u² − c²) + c cᵀ, c = κ p (p the prediction; each c_i at most
    √(0.9 var_i/R), the common part never more than the point's simulation variance); the marginal of a point is
    u² as before. Residuals are whitened to r_w = (I − α v̂ v̂ᵀ) D^(-1/2) r (D = diag(u² − c²), v = D^(-1/2) c, α =
    1 − 1/√(1 + |v|²)), so χ² = |r_w|² = rᵀ Σ⁻¹ r; models are compared by their deviance χ² + ln det Σ (−2 ln L up
    to a constant)."""

    COMMON_SHARE_MAX = 0.9  # the most of a point's simulation variance var/R its common part may take

    def __init__(self, data: MeasuredData, replicates: int, jacobian: np.ndarray, var_floor=0.0, common=None):
        self.var_floor = var_floor  # (C, Q) or (Q,): the least simulation variance a prediction is given
        self.y = data.values
        self.sd = data.sd
        self.replicates = replicates
        self.J = jacobian
        self.rows = data.fitted
        mask = np.zeros_like(self.y, bool)
        mask[self.rows] = np.isfinite(self.y[self.rows])
        self.mask = mask
        self.n = int(mask.sum())
        self.p_free = jacobian.shape[2]
        q = self.y.shape[1]
        self.common = np.zeros(q) if common is None else np.where(np.isfinite(common), np.asarray(common, float), 0.0)

    def u(self, var: np.ndarray) -> np.ndarray:
        """A point's standard uncertainty (C, Q) [quantity unit]: √(sd² + var/R), its common part included."""
        # an interpolated or shifted variance can fall below what any run gives (to 0 where extrapolated):
        # floored at half the baseline's noise model, the least a real run's shrunk variance can be
        return np.sqrt(self.sd**2 + self._sim_var(var))

    def _sim_var(self, var: np.ndarray) -> np.ndarray:
        return np.maximum(var, self.var_floor) / self.replicates

    def _scales(self, predicted: np.ndarray, var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d, c), both (C, Q) [quantity unit]: the independent part of a point's uncertainty and its common part
        (d² + c² = u²)."""
        sim = self._sim_var(var)
        if not np.any(self.common > 0.0):  # the default: the conditions' errors independent
            return np.sqrt(self.sd**2 + sim), np.zeros_like(sim)
        c = np.sign(predicted) * np.minimum(np.abs(self.common * predicted), np.sqrt(self.COMMON_SHARE_MAX * sim))
        c = np.where(np.isfinite(c), c, 0.0)
        d = np.sqrt(self.sd**2 + sim - c**2)
        return d, c

    def _whiten(self, a: np.ndarray, v: np.ndarray, mask) -> tuple[np.ndarray, float]:
        """``a`` (C, Q[, P]) already divided by d, whitened for the common part over each quantity's masked rows
        (Σ_d = I + v vᵀ, v = c / d: its inverse square root I − α v̂ v̂ᵀ, α = 1 − 1/√(1 + |v|²), the symmetric root,
        which changes each residual least); and ln det Σ_d summed over the quantities."""
        if not np.any(self.common > 0.0):
            return a, 0.0
        out = np.array(a, dtype=float, copy=True)
        log_det = 0.0
        for q in np.flatnonzero(self.common > 0.0):
            rows = mask[:, q]
            if not rows.any():
                continue
            vq = v[rows, q]
            n2 = float(vq @ vq)
            if not n2 > 0.0 or not math.isfinite(n2):
                continue
            vh = vq / math.sqrt(n2)
            alpha = 1.0 - 1.0 / math.sqrt(1.0 + n2)
            block = out[rows, q]
            out[rows, q] = block - alpha * np.multiply.outer(vh, vh @ block)
            log_det += math.log1p(n2)
        return out, log_det

    def whitened(self, predicted: np.ndarray, var: np.ndarray, mask=None) -> np.ndarray:
        mask = self.mask if mask is None else mask
        d, c = self._scales(predicted, var)
        return self._whiten((self.y - predicted) / d, c / d, mask)[0][mask]

    def fit_free(self, predicted, var, mask=None) -> tuple[np.ndarray, float, float]:
        """Best linear step of the free parameters for ``predicted`` (at δ = 0); the χ² and deviance left."""
        mask = self.mask if mask is None else mask
        d, c = self._scales(predicted, var)
        r, log_det = self._whiten((self.y - predicted) / d, c / d, mask)
        jw = self._whiten(self.J / d[..., None], c / d, mask)[0] if self.p_free else self.J
        delta, rest = stats.least_squares(jw[mask], r[mask])
        chi2 = float(rest @ rest)
        return delta, chi2, chi2 + float(np.sum(2.0 * np.log(d[mask]))) + log_det

    def free_covariance(self, predicted, var, mask=None) -> np.ndarray:
        """The free parameters' linearised covariance at ``predicted`` (P, P) [parameter units²]: (J_wᵀ J_w)⁻¹ of the
        whitened Jacobian, by its singular values; a direction the design does not constrain (a singular value below
        1e-9 of the largest, or none) has infinite variance, not zero."""
        mask = self.mask if mask is None else mask
        d, c = self._scales(predicted, var)
        jw = self._whiten(self.J / d[..., None], c / d, mask)[0][mask]
        jw = np.where(np.isfinite(jw), jw, 0.0)
        _, sv, vt = np.linalg.svd(jw, full_matrices=True)
        sv = np.concatenate([sv, np.zeros(vt.shape[0] - len(sv))])
        ok = sv > 1e-9 * (sv.max() if sv.size and sv.max() > 0 else 1.0)
        share = vt**2  # (direction, parameter)
        finite = np.where(ok, 1.0 / np.where(ok, sv, 1.0) ** 2, 0.0)
        cov = np.einsum("ki,k,kj->ij", vt, finite, vt)
        # a parameter with a share in an unconstrained direction has infinite variance (its covariances NaN)
        loose = np.any((~ok)[:, None] & (share > 1e-12), axis=0)
        cov[loose, :] = np.nan
        cov[:, loose] = np.nan
        cov[loose, loose] = np.inf
        return cov

    def chi2(self, predicted, var, mask=None) -> tuple[float, float]:
        """χ² and deviance of a prediction as it is (no free step)."""
        mask = self.mask if mask is None else mask
        d, c = self._scales(predicted, var)
        r, log_det = self._whiten((self.y - predicted) / d, c / d, mask)
        chi2 = float(np.sum(r[mask] ** 2))
        return chi2, chi2 + float(np.sum(2.0 * np.log(d[mask]))) + log_det

    def shifted(self, predicted: np.ndarray, delta: np.ndarray) -> np.ndarray:
        return predicted + (self.J @ delta if len(delta) else 0.0)

    def profile(self, response: _Response, grid: np.ndarray, mask=None, scaled: bool = False) -> np.ndarray:
        """Deviance of the interpolated response at every value of ``grid`` (free step refitted each; ``scaled``:
        the simulation noise scaled by the scatter of the runs, :meth:`_Response.at`)."""
        return np.array([self.fit_free(*response.at(t, scaled), mask)[2] for t in grid])

    def best(self, response: _Response, bounds, mask=None) -> tuple[float, float, float, np.ndarray]:
        """The value within ``bounds`` minimising the deviance of the interpolated response (a grid of 401
        values that includes every simulated value, then 201 between the neighbours of its best: a resolution
        of 1e-5 of the range, where 1/400 of it was 2 % of the paper-sized cohesion's value); its χ², deviance
        and free step."""
        lo, hi = bounds
        grid = np.unique(np.concatenate([np.linspace(lo, hi, 401),
                                         [v for v in response.values() if lo <= v <= hi]]))
        dev = self.profile(response, grid, mask)
        i = int(np.argmin(dev))
        if len(grid) > 2:
            fine = np.linspace(grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)], 201)
            fine_dev = self.profile(response, fine, mask)
            j = int(np.argmin(fine_dev))
            theta = float(fine[j]) if fine_dev[j] < dev[i] else float(grid[i])
        else:
            theta = float(grid[i])
        delta, chi2, d = self.fit_free(*response.at(theta), mask)
        return theta, chi2, d, delta

    def loo(self, response: _Response, bounds) -> float:
        """Leave-one-condition-out RMS of the whitened error: each fitted row predicted by the model
        fitted (its value, if it has one, and the free step) to the other rows."""
        errs = []
        for r in self.rows:
            keep = self.mask.copy()
            keep[r] = False
            if not keep.any() or not self.mask[r].any():
                continue
            if response.effect is not None:
                theta, _, _, delta = self.best(response, bounds, keep)
                pred, var = response.at(theta)
            else:
                pred, var = response.at(response.values()[0])
                delta = self.fit_free(pred, var, keep)[0]
            one = np.zeros_like(self.mask)
            one[r] = self.mask[r]
            errs.extend(self.whitened(self.shifted(pred, delta), var, one).tolist())
        return float(np.sqrt(np.mean(np.square(errs)))) if errs else math.nan


# --------------------------------------------------------------------------------------------



FREE_ITERATIONS = 4
"""Whole Gauss–Newton steps the free parameters' iteration (the null model, step 2) runs at most, each a real run
set (with a half step where the whole made the fit worse or was refused: :func:`_free_null_model`)."""

FREE_MIN_GAIN = 1.0
"""The iteration stops where the linearised model promises less χ² than this per free parameter from a further step
(Δχ² = 1: one standard uncertainty of one parameter; the prediction's own noise projected on p free directions
promises about p on average, so a smaller promise would chase the noise)."""


def _free_null_model(problem: _Problem, simulate, mean_var, free: tuple, free_values: dict, free_settings,
                     steps: dict, chi2_before: float, y_base: np.ndarray, v_base: np.ndarray, notes: list) -> tuple:
    """The null model with the free parameters refitted (step 2): (their step from the scene's values [parameter
    units], its prediction and variance (C, Q)), always a point that ran. A Gauss–Newton iteration on real run sets:
    each step is the linear least-squares step from the last point that ran, simulated; where it made the fit worse
    (or the physics refused its runs) half the step is run, and where that is no better either the iteration stops
    at the last point. After each step taken the Jacobian is updated by Broyden's rank-one secant, J += (Δy − J Δδ)
    Δδᵀ / |Δδ|² over each (condition, quantity) (unchanged where a prediction is missing), so a curved response (a
    triaxial peak through N(φ = atan f)) is followed where one linearised step ended 1.5 % short; a step shorter
    than half the finite-difference step (:func:`_free_step`) leaves J as it is (its secant would carry more of the
    runs' noise than the finite difference). It stops after :data:`FREE_ITERATIONS` whole steps or when the
    linearised model promises less than :data:`FREE_MIN_GAIN` a free parameter from a further step (not at
    "consistent with noise": the free parameters' values are reported, and a value a standard uncertainty short of
    the optimum is within the noise too). ``problem.J`` is left as updated: the candidates' free steps (steps 3-4)
    are linearised about the null model with it."""
    h = np.array([abs(steps[p]) for p in free])

    def moves(a, b) -> str:
        return ", ".join(f"{p} {free_values[p] + x:.4g} -> {free_values[p] + y:.4g}" for p, x, y in zip(free, a, b))

    point = (chi2_before, np.zeros(len(free)), y_base, v_base)  # the linearisation point: a real run set
    history = [chi2_before]
    events = []  # what made a step other than a whole step taken
    stopped = ""
    for iteration in range(1, FREE_ITERATIONS + 1):
        chi2_at, delta_at, pred_at, var_at = point
        step, chi2_linear, _ = problem.fit_free(pred_at, var_at)
        if iteration > 1 and chi2_at - chi2_linear < FREE_MIN_GAIN * len(free):
            stopped = f"a further step promised chi2 {chi2_at:.4g} -> {chi2_linear:.4g}"
            break
        taken = None
        for fraction in (1.0, 0.5):
            delta = delta_at + fraction * step
            stage = "null-free-fit" + ("" if iteration == 1 else f"-{iteration}") + ("-half" if fraction < 1 else "")
            what = f"step {iteration}{' (half)' if fraction < 1 else ''} ({moves(delta_at, delta)})"
            try:
                pred, var = mean_var(simulate(free_settings(delta), stage))
            except RunFailed as exc:
                notes.append(f"the free parameters' {what}: runs failed ({str(exc)[:300]})")
                events.append(f"{what} could not be run")
                continue
            chi2 = problem.chi2(pred, var)[0]
            if chi2 <= chi2_at:
                taken = (chi2, delta, pred, var)
                if fraction < 1.0:
                    events.append(f"step {iteration} was halved")
                break
            events.append(f"{what} made the fit worse in real runs (chi2 {chi2_at:.4g} -> {chi2:.4g})")
        if taken is None:
            stopped = (f"neither step {iteration} nor its half improved on chi2 {chi2_at:.4g}"
                       + ("" if iteration > 1 else ": the null model keeps the parameters as given, the response to "
                          "them is not linear over that range"))
            break
        moved = taken[1] - delta_at
        if np.linalg.norm(moved / h) >= 0.5:
            linear = problem.J @ moved
            dy = np.where(np.isfinite(taken[2]) & np.isfinite(pred_at), taken[2] - pred_at, linear)
            problem.J = problem.J + np.multiply.outer(dy - linear, moved) / float(moved @ moved)
        point = taken
        history.append(taken[0])
    else:
        chi2_at, _, pred_at, var_at = point
        chi2_linear = problem.fit_free(pred_at, var_at)[1]
        if chi2_at - chi2_linear >= FREE_MIN_GAIN * len(free):
            stopped = (f"the {FREE_ITERATIONS} steps were spent while a further one still promised chi2 "
                       f"{chi2_at:.4g} -> {chi2_linear:.4g}: the value is not converged")
    if len(history) > 2 or events:
        notes.append(f"the free parameters' Gauss-Newton iteration: {len(history) - 1} step(s) taken, chi2 "
                     + " -> ".join(f"{c:.4g}" for c in history) + f" ({moves(np.zeros(len(free)), point[1])})"
                     + "".join(f"; {e}" for e in events) + (f"; stopped: {stopped}" if stopped else ""))
    return point[1], point[2], point[3]


def _pair_shifts(effect: Effect, entry: dict) -> tuple[float, float]:
    """For a pair with the added effect ``entry`` (a fitted candidate): (the least shift of its value from its fit
    that is another explanation, not two parameters' ordinary correlation: :data:`COMBINATION_SHIFT` of its change
    from the scene's value and its interval's width; the least share of that change it keeps to act at all, below
    which the pair is the other effect alone) [unit of its parameter]."""
    change = abs(entry["value"] - effect.off)
    lo, hi = entry["interval"]
    return max(COMBINATION_SHIFT * change, hi - lo), COMBINATION_SHIFT * change


def _free_step(scene: Scene, path: str, effects: list) -> float:
    for e in effects:
        if e.parameter == path:
            return min((lv - e.off for lv in e.levels), key=abs)
    value = float(get_parameter(scene, path))
    return 0.1 * abs(value) if value != 0 else 0.1


def preflight(scene: Scene, settings_list: list, *, lab: bool = False) -> list[str]:
    """Problems of the scenes the loop will run (each settings dict applied to ``scene``), found without
    running: the scene's validation and its contact pair table (a pair value a part needs but no
    material or pair gives); with ``lab``, the table of the lab test's materials (soil and walls: the
    tools are not in a lab test)."""
    from ..scene.build import model_builder
    from ..scene.file_bed import bed_radius_range
    from ..scene.validate import problems as scene_problems
    from ..sweep.plan import scene_for

    found = []
    base = {p.path for p in scene_problems(scene)}
    for label, settings in settings_list:
        try:
            changed = scene_for(scene, settings)
        except (KeyError, TypeError, ValueError) as exc:
            found.append(f"{label}: {exc}")
            continue
        if not lab:  # a lab test builds only the soil and its walls: the tools' and the bin's checks do not apply
            found += [f"{label}: {p.path}: {p.message}" for p in scene_problems(changed) if p.path not in base]
        r = float(bed_radius_range(changed.bed)[1])
        centre = np.array([[0.5 * changed.bin.length, 0.5 * changed.bin.width, 2.0 * r]])
        try:
            if lab:
                from ..lab.shear_box import sample_builder

                builder = sample_builder(changed, centre, np.array([r]))
            else:
                builder = model_builder(changed, centre, np.array([r]))
            part_set = changed.contact.part_set
            builder.pair_table.columns(part_set.columns, part_set.pair_properties)
        except (ValueError, KeyError) as exc:
            found.append(f"{label}: {exc}")
    return found


def _check_lab_rows(scene: Scene, data: MeasuredData, lab_settings: dict) -> None:
    """Every lab row with the ``--set`` lab settings must be a test that can run (a triaxial prism at least
    :data:`~warpdem.lab.triaxial.MIN_DIAMETERS` of the scene's spheres wide); raises CalibrationError naming it."""
    from ..lab.conditions import TRIAXIAL, LabConditionError, check_lab
    from ..lab.triaxial import TriaxialError, check

    found = []
    for r, c in enumerate(data.conditions):
        try:
            kind, stress, shape = check_lab({**lab_settings, **c})
            if kind == TRIAXIAL:
                check(scene, shape, [stress])
        except (LabConditionError, TriaxialError) as exc:
            found.append(f"data row {r + 1}{' with --set ' + ', '.join(lab_settings) if lab_settings else ''}: {exc}")
    if found:
        raise CalibrationError("the lab tests cannot run:\n  - " + "\n  - ".join(dict.fromkeys(found)))


def calibrate(measured, scene, out, *, effects="all", free=(), settings=None, window=None, replicates: int = 3,
              replicate_mode: str = "auto", replicate_shift: float | None = None, device: str = "cpu", workers: int = 0,
              scheduler: str | None = None, client=None, cache=None, alpha: float = 0.01, bic_margin: float = 6.0,
              loo_ratio: float = 0.9, separation: float = 3.0, max_evaluations: int = 3, fit_top: int = 3,
              second_effect: bool = True, overwrite: bool = False, plots: bool = True, recheck_outliers: bool = True,
              common_offset: bool = False, combination_levels: int = COMBINATION_LEVELS,
              progress=None) -> Calibration:
    """Calibrate ``scene`` against ``measured`` data and write the report into ``out``.

    Args:
        measured: A CSV path (:func:`~warpdem.calibration.measured.read_measured`) or :class:`MeasuredData`.
        scene: A scene file path or :class:`~warpdem.scene.Scene`.
        out: Report folder: report.md, report.json, calibrated.usda, PNGs (created; an existing report
            is refused unless ``overwrite``).
        effects: Candidate effects, "all" or names (:func:`~warpdem.calibration.effects.library`).
        free: Base parameters refitted with every candidate (scene paths, e.g. ``soil.friction``).
        settings: Settings of every run (path -> value): scene paths change the scene before anything
            (they are part of the calibrated scene); ``lab.*`` paths set the lab test of lab data
            (:data:`~warpdem.lab.conditions.LAB_PARAMETERS`, e.g. ``{"lab.displacement": 0.005}``).
        window: Travel window [m] (from, to) of the force statistics (default: the second half).
        replicates: Realisations per condition (≥ 2: the noise is measured from them).
        replicate_mode: How replicates differ (:func:`~warpdem.calibration.runs.replicate_settings`): "seed"
            (their own beds), "shift" (the tool shifted sideways on one bed), "auto" (seed; shift for file beds).
        replicate_shift: Lateral tool shift between replicates in "shift" mode [m] (default half a diameter).
        device, workers, scheduler, client: Where the DEM runs go (see :func:`warpdem.sweep.run_sweep`).
        cache: Run cache folder (default ``out/cache``); give one folder to reuse runs across data sets.
        alpha: Significance of the χ² test of "consistent with noise".
        bic_margin: ΔBIC an effect must beat (6: strong evidence).
        loo_ratio: Its leave-one-out error must be below this times the null model's.
        separation: Fitted candidates whose predictions differ by fewer combined standard uncertainties
            (root sum of squares over the design), or whose BIC is within ``bic_margin`` of the chosen
            one's, or that fit within the noise as well with a pattern parallel to the chosen one's
            (:data:`PARALLEL_COSINE`), are indistinguishable.
        max_evaluations: Real run sets per fitted candidate beyond its levels (run sets the physics refused
            count apart: as many again at most).
        fit_top: Candidates fitted with real runs (and any other whose interpolated ΔBIC is within ``bic_margin``
            of the best).
        second_effect: Try a second effect when one was added and the residual is still above noise.
        recheck_outliers: Run a condition the baseline misses by :data:`OUTLIER_SIGMA` or more on as many beds
            again, and give every model's prediction there at least the variance of all those runs; only where
            the flagged points carry the residual alone (at most :data:`OUTLIER_SHARE` of the conditions, the
            others consistent with noise: an effect the model lacks moves them all, and that is not rechecked).
        common_offset: Take the replicate beds' common offset into χ², the BIC and the intervals (a rank-one part of
            each quantity's covariance, :class:`_Problem`); off by default: on the CI blade's eight data sets it made
            the recoveries worse (one effect named wrongly; tools/BENCHMARKS.md 2026-12-24 evening). Reported either
            way (``noise``).
        combination_levels: Values of the added effect at which each pair that fits as well as the one is run
            (:data:`COMBINATION_LEVELS`; 1: the interpolated pair's value alone; 0: no pairs sought).
        progress: Called with a line of text per stage (default: nothing).
    """
    from ..scene.usd_read import load_scene

    start = time.perf_counter()
    say = progress or (lambda text: None)
    out = Path(out)
    if (out / "report.json").exists() and not overwrite:
        raise CalibrationError(f"{out}: holds a calibration report already; pass --overwrite or another folder")
    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    settings = dict(settings or {})
    lab_settings = {k: v for k, v in settings.items() if is_lab_path(k)}
    scene_settings = {k: v for k, v in settings.items() if not is_lab_path(k)}
    if scene_settings:
        from ..sweep.plan import scene_for

        try:
            scene = scene_for(scene, scene_settings)
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"--set: {exc}") from None
    if replicates < 2:
        raise CalibrationError("replicates must be >= 2: the simulation's noise is measured from them")
    if fit_top < 1:
        raise CalibrationError(f"fit_top = {fit_top}: at least the leading candidate must be fitted with real runs "
                               "(--fit-top 1 or more)")
    free = tuple(free or ())
    for path in free:
        try:
            value = get_parameter(scene, path)
        except KeyError as exc:
            raise CalibrationError(f"--free {path}: not a parameter of scene '{scene.name}' ({exc})") from None
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise CalibrationError(f"--free {path}: {value!r} is not a number")
    data = measured if isinstance(measured, MeasuredData) else read_measured(measured, scene)
    lab = is_lab_data(data)
    if lab_settings and not lab:
        raise CalibrationError(f"--set {', '.join(lab_settings)}: lab settings, but the data are not lab tests "
                               "(no lab.normal_stress or lab.confining_pressure column)")
    if lab:
        _check_lab_rows(scene, data, lab_settings)
    if lab and replicate_mode == "auto":
        replicate_mode = "lab"
    candidates = list(select(scene, effects, free=free, lab=lab))
    checks = [(f"effect {e.name} at {v:g} {e.unit}", settings_of(scene, [(e, v)])) for e in candidates
              for v in (max(e.levels), e.bounds[1])]
    checks += [(f"--free {p}", {p: float(get_parameter(scene, p)) * 1.1 + 1e-6}) for p in free]
    found = preflight(scene, checks, lab=lab)
    if found:
        raise CalibrationError("the calibration's runs would fail:\n  - " + "\n  - ".join(found))
    out.mkdir(parents=True, exist_ok=True)
    runs = RunCache(scene, Path(cache) if cache else out / "cache", device=device, workers=workers,
                    scheduler=scheduler, client=client, window=window, progress=say)
    conditions = [{**lab_settings, **c} for c in data.conditions]
    Q = list(data.quantities)
    allq = list(QUANTITIES)
    replicas = replicate_settings(scene, replicates, mode=replicate_mode, shift=replicate_shift)
    notes: list[str] = []

    def simulate(settings: dict, stage: str) -> np.ndarray:
        """(C, R, all quantities) replicate values of every condition with ``settings``."""
        return runs.means(conditions, replicas, allq, settings, stage)

    qi = [allq.index(q) for q in Q]

    def mean_var(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Replicate mean and the noise variance of one run (C, Q): each condition's replicate variance
        shrunk half-way to its quantity's noise model over the conditions (:func:`stats.noise_model`)."""
        v = values[..., qi]
        mean, var = v.mean(axis=1), v.var(axis=1, ddof=1)
        return mean, 0.5 * (var + stats.noise_model(mean, var)[0])

    # 1. noise
    base_all = simulate({}, "baseline")
    y_base, v_base = mean_var(base_all)
    base_var = base_all[..., qi].var(axis=1, ddof=1)  # the measured quantities only
    pooled = np.nanmean(base_var, axis=0)
    base_target, noise_abs, noise_rel = stats.noise_model(y_base, base_var)
    measured_points = np.isfinite(data.values)
    u_base = np.sqrt(data.sd**2 + v_base / replicates)
    if not np.all(np.isfinite(u_base[measured_points])) or np.any(u_base[measured_points] <= 0):
        raise CalibrationError("the simulation's replicates gave no spread and the data no uncertainty: "
                               "give <quantity>_sd columns or more replicates")
    noise = {q: {"simulation_sd": float(np.sqrt(pooled[j])),
                 "simulation_sd_of_mean": float(np.sqrt(pooled[j] / replicates)),
                 "simulation_sd_model": {"absolute": float(noise_abs[j]), "relative": float(noise_rel[j])},
                 "measured_sd_mean": float(np.mean(data.sd[:, j])) if data.sd_given[j] else None,
                 "replicates": replicates, "replicate_settings": replicas}
             for j, q in enumerate(Q)}
    for j, q in enumerate(Q):
        if not data.sd_given[j]:
            notes.append(f"{q}: the data give no uncertainty ({q}_sd); only the simulation's own noise is used, "
                         "so significance is overstated if the measurement scatters more")
    # a condition that carries the residual is replicated again before the residual is believed: where the baseline
    # misses a measured point by OUTLIER_SIGMA combined uncertainties or more, ``replicates`` more beds run it, and
    # the variance of all 2R runs there is the least variance any model's prediction of that point is given (the
    # means stay those of the first R, as every other model's: their differences share the beds)
    # -- only where those points carry the residual alone: where the rest of the design is itself off (an effect the
    # model lacks moves every condition), it is the model's residual, not a few points' noise, and is not rechecked
    var_floor = 0.5 * base_target
    if recheck_outliers:
        whitened = np.where(measured_points, (data.values - y_base) / u_base, 0.0)
        flagged = [int(c) for c in data.fitted if np.nanmax(np.abs(whitened[c])) >= OUTLIER_SIGMA]
        rest = np.array([c for c in data.fitted if c not in flagged], dtype=int)
        rest_points = measured_points[rest] if len(rest) else np.zeros((0, len(Q)), dtype=bool)
        chi2_rest = float(np.sum(whitened[rest][rest_points] ** 2)) if len(rest) else 0.0
        few = len(flagged) <= OUTLIER_SHARE * len(data.fitted)
        if flagged and not (few and stats.consistent_with_noise(chi2_rest, int(rest_points.sum()), alpha=alpha)):
            others = (f"the others are off too (chi2 {chi2_rest:.4g} for {int(rest_points.sum())} points)" if few
                      else f"more than {OUTLIER_SHARE:.0%} of them")
            notes.append(f"{len(flagged)} of {len(data.fitted)} conditions are missed by {OUTLIER_SIGMA:g} or more "
                         f"combined uncertainties, {others}: a residual over the design, not rechecked")
            flagged = []
        if flagged:
            more = replicate_settings(scene, 2 * replicates, mode=replicate_mode, shift=replicate_shift)[replicates:]
            extra = runs.means([conditions[c] for c in flagged], more, allq, {}, "baseline-recheck")
            both = np.concatenate([base_all[flagged][..., qi], extra[..., qi]], axis=1)
            var_floor[flagged] = np.maximum(var_floor[flagged], both.var(axis=1, ddof=1))
            rose = [(c, j) for c in flagged for j in range(len(Q))
                    if measured_points[c, j] and var_floor[c, j] > 2.0 * v_base[c, j]]
            notes.append(f"{len(flagged)} condition(s) missed by {OUTLIER_SIGMA:g} or more combined uncertainties "
                         f"were run on {replicates} more beds: the noise of " + (", ".join(
                             f"{Q[j]} of condition {c + 1}"
                             f" (sd {math.sqrt(v_base[c, j]):.3g} -> {math.sqrt(var_floor[c, j]):.3g})"
                             for c, j in rose) or "none of them") + " was understated by its first replicates")

    # the library's levels (step 3) run now: with the baseline they measure how far the replicate beds run above or
    # below one another at every condition alike, and the mean of R beds carries that common offset / sqrt(R) into
    # every model's prediction (the problem's covariance, :class:`_Problem`)
    levels = [(e, float(level)) for e in candidates for level in e.levels]
    try:  # every level of every candidate as one stage (one pool; on a GPU, one batch)
        level_values = dict(zip(levels, runs.means_many(conditions, replicas, allq,
                                                        [settings_of(scene, [lv]) for lv in levels], "library")))
    except RunFailed:  # some level failed: run them one by one to know which (a refusal is kept, not run again)
        level_values = {}
        for lv in levels:
            try:
                level_values[lv] = simulate(settings_of(scene, [lv]), f"effect-{lv[0].name}")
            except RunFailed:
                pass  # said where its response is made (step 3)
    sets = [base_all[..., qi]] + [v[..., qi] for v in level_values.values() if v is not None]
    bed_offset, bed_offset_sd = stats.bed_offsets(sets)
    offset_sd = stats.common_offset_sd(sets) if bed_offset.size else np.zeros(len(Q))
    common = np.where(np.isfinite(offset_sd), offset_sd, 0.0) / math.sqrt(replicates)
    if not common_offset:  # reported below, not in the likelihood
        common = np.zeros(len(Q))

    # 2. baseline, and the free parameters
    jac = np.zeros(y_base.shape + (len(free),))
    steps = {}
    for k, path in enumerate(free):
        h = _free_step(scene, path, candidates)
        steps[path] = h
        shifted, _ = mean_var(simulate({path: float(get_parameter(scene, path)) + h}, f"free-{path}"))
        jac[..., k] = (shifted - y_base) / h
    problem = _Problem(data, replicates, jac, var_floor=var_floor, common=common)
    N = problem.n
    chi2_before, _ = problem.chi2(y_base, v_base)
    free_values = {p: float(get_parameter(scene, p)) for p in free}

    def free_settings(delta) -> dict:
        return {p: free_values[p] + float(d) for p, d in zip(free, delta)}

    null_delta = problem.fit_free(y_base, v_base)[0]
    null_pred, null_var = y_base, v_base
    if len(free):
        null_delta, null_pred, null_var = _free_null_model(problem, simulate, mean_var, free, free_values,
                                                           free_settings, steps, chi2_before, y_base, v_base, notes)
    chi2_null, dev_null = problem.chi2(null_pred, null_var)
    dof_null = N - len(free)
    bic_null = dev_null + len(free) * math.log(N)
    loo_null = problem.loo(_Response(None, {0.0: (null_pred, null_var)}, {}), None)  # the free step refitted from it
    say(f"baseline: chi2/dof {chi2_before / max(N, 1):.2f} before, {chi2_null / max(dof_null, 1):.2f} "
        f"with the free parameters refitted ({N} points)")

    # 3. attribution: the library's response patterns
    def exclude(response: _Response, effect: Effect, theta: float, exc: Exception) -> None:
        """Runs at ``theta`` failed: search only values nearer ``off`` from now on (and remember the refused
        value: :func:`toward_refusal` then bisects between it and the nearest value that ran)."""
        if theta == effect.off:  # the effect is off there: the runs were refused for the free parameters' values
            notes.append(f"{effect.name} at the scene's own {theta:.4g} {effect.unit}, the free parameters refitted: "
                         f"runs failed ({str(exc)[:300]}); its search is not limited by it")
            return
        lo, hi = response.bounds
        span = effect.bounds[1] - effect.bounds[0]
        below, above = response.refused
        if theta >= effect.off:
            hi = min(hi, theta - 0.01 * span)
            above = theta if above is None else min(above, theta)
        else:
            lo = max(lo, theta + 0.01 * span)
            below = theta if below is None else max(below, theta)
        response.refused = (below, above)
        response.bounds = (lo, max(hi, lo))
        notes.append(f"{effect.name} at {theta:.4g} {effect.unit}: runs failed ({str(exc)[:300]}); its search is "
                     f"limited to {lo:.4g} .. {hi:.4g} {effect.unit}")

    responses = {}
    for e in list(candidates):
        points = {float(e.off): (y_base, v_base)}
        limits = list(e.bounds)
        for level in map(float, e.levels):
            try:
                values = level_values.get((e, level))
                if values is None:
                    values = simulate(settings_of(scene, [(e, level)]), f"effect-{e.name}")
                points[level] = mean_var(values)
            except RunFailed as exc:
                notes.append(f"{e.name} at its level {level:g} {e.unit}: runs failed ({str(exc)[:300]}): level "
                             "dropped")
                if level > e.off:
                    limits[1] = min(limits[1], level)
                else:
                    limits[0] = max(limits[0], level)
        if len(points) < 2:
            notes.append(f"{e.name}: no level of it ran; not a candidate here")
            candidates.remove(e)
            continue
        responses[e.name] = _Response(e, points, {}, bounds=tuple(limits), replicates=replicates)

    # the beds' offsets common to every condition (measured above; in the problem's covariance)
    for j, q in enumerate(Q):
        if bed_offset.size:
            if not math.isfinite(bed_offset_sd[j]):  # a quantity about zero (a side force): no relative offset
                continue
            noise[q]["bed_offsets_relative"] = [float(x) for x in bed_offset[:, j]]
            noise[q]["bed_offset_sd_relative"] = float(bed_offset_sd[j])
            noise[q]["bed_offset_run_sets"] = len(sets)
            noise[q]["common_offset_sd_relative"] = float(offset_sd[j])  # the independent errors' share taken out
            noise[q]["common_offset_sd_of_mean_relative"] = float(offset_sd[j] / math.sqrt(replicates))
            noise[q]["common_offset_in_likelihood"] = bool(common_offset)  # (_Problem)

    def on_model(e: Effect, model_pred, model_var) -> _Response:
        """The library response of ``e`` added to a model's prediction (its sensitivity, not its runs)."""
        base = responses[e.name]
        return _Response(e, {v: (model_pred + (m - y_base), np.maximum(model_var + (var - v_base), 0.0))
                             for v, (m, var) in base.points.items()}, {}, levels_real=False, bounds=base.bounds,
                         replicates=replicates)

    def optimum_tolerance(effect: Effect, theta: float) -> float:
        """How near [unit of the parameter] a simulated value must be to stand for the optimum ``theta``: 3 % of
        it, or 0.2 % of the plausible range."""
        return max(0.03 * abs(theta), 0.002 * (effect.bounds[1] - effect.bounds[0]))

    def beyond(response: _Response, effect: Effect, theta: float, tol: float) -> float | None:
        """Where to simulate next when the optimum ``theta`` sits on the outermost simulated value and the
        plausible range goes on (the interpolation cannot judge past its last value: a response that saturates
        there, as soil friction's does, is pinned on it); None when it is not pinned. The step is the outer
        spacing of the values or half their distance from the scene's own value, whichever is larger."""
        xs, (lo, hi) = response.values(), response.bounds
        if len(xs) < 2:
            return None
        if abs(theta - xs[-1]) <= tol and hi - xs[-1] > tol:
            return float(min(hi, xs[-1] + max(xs[-1] - xs[-2], 0.5 * abs(xs[-1] - effect.off))))
        if abs(theta - xs[0]) <= tol and xs[0] - lo > tol:
            return float(max(lo, xs[0] - max(xs[1] - xs[0], 0.5 * abs(effect.off - xs[0]))))
        return None

    def rank(model_pred, model_var, model_dev, model_chi2, model_dof, exclude=()) -> list:
        ranking = []
        for e in candidates:
            if e.name in exclude:
                continue
            response = on_model(e, model_pred, model_var)
            theta, chi2, dev, _ = problem.best(response, response.bounds)
            explained = (model_chi2 - chi2) / max(model_chi2 - model_dof, 1e-9)
            pinned = beyond(response, e, theta, optimum_tolerance(e, theta)) is not None
            ranking.append({"effect": e.name, "parameter": e.parameter, "unit": e.unit, "value": theta,
                            "pinned": pinned,
                            "chi2": chi2, "delta_bic": dev - model_dev + math.log(N),
                            "explained_fraction": float(min(max(explained, 0.0), 1.0)),
                            "cross_validated_rmse": problem.loo(response, response.bounds), "stage": "interpolated"})
        ranking.sort(key=lambda r: r["delta_bic"])
        return ranking

    null_consistent = stats.consistent_with_noise(chi2_null, dof_null, alpha=alpha)
    ranking = rank(null_pred, null_var, dev_null, chi2_null, dof_null)
    say("ranking: " + ", ".join(f"{r['effect']} dBIC {r['delta_bic']:.1f}" for r in ranking[:4]))

    # 4. fit the leading candidates with real runs
    def run_at(effect, theta, delta, fixed, delta0, stage, response) -> tuple:
        settings = {**settings_of(scene, fixed + [(effect, theta)]), **free_settings(delta0 + delta)}
        mean, var = mean_var(simulate(settings, stage))
        response.real[theta] = (mean, var, delta, settings)
        response.points[theta] = (mean - (problem.J @ delta if len(delta) else 0.0), var)
        return mean, var

    def at_optimum(response: _Response, effect: Effect, theta: float, chi2_min: float):
        """Whether a simulated value v stands for the optimum ``theta``: within 3 % of it (or 0.2 % of the
        plausible range) and inside the optimum's interval (:func:`interval`), so that where the data pin the
        value closer than 3 % (low noise: the paper-sized bed) the fit goes on to the value itself."""
        tol = optimum_tolerance(effect, theta)
        lo, hi = interval(response, effect, chi2_min, max(N - len(free) - 1, 1), theta)
        floor = 0.0005 * (effect.bounds[1] - effect.bounds[0])  # a value this near is the optimum whatever the interval
        return lambda v: abs(v - theta) <= tol and (lo <= v <= hi or abs(v - theta) <= floor)

    def toward_refusal(response: _Response, theta: float) -> float:
        """The value to simulate for the optimum ``theta``: ``theta`` itself, or, where it lies past every value
        that ran toward one whose runs were refused (a time-step or overlap guard), at most half way from the
        last value that ran to the refused one: the refusal limit is bracketed in a few tries, not a percent of
        the range at a time, and a value between the two is not given up untried."""
        below, above = response.refused
        xs = response.values()
        if above is not None:
            ran = [v for v in xs if v < above]
            if ran and theta > max(ran):
                return float(min(theta, 0.5 * (max(ran) + above)))
        if below is not None:
            ran = [v for v in xs if v > below]
            if ran and theta < min(ran):
                return float(max(theta, 0.5 * (min(ran) + below)))
        return theta

    def fit_real(effect: Effect, response: _Response, fixed: list, delta0, stage: str) -> _Fit:
        tries = {"ran": 0, "refused": 0}  # a refused run set costs no simulation: it counts apart

        def attempt(theta, delta) -> None:
            try:
                run_at(effect, theta, delta, fixed, delta0, stage, response)
                tries["ran"] += 1
            except RunFailed as exc:
                exclude(response, effect, theta, exc)
                tries["refused"] += 1

        while tries["ran"] < max_evaluations and tries["refused"] < max_evaluations:
            theta, chi2_at, _, delta = problem.best(response, response.bounds)
            near = at_optimum(response, effect, theta, chi2_at)  # a simulated value this near is the optimum
            further = beyond(response, effect, theta, optimum_tolerance(effect, theta))
            if further is not None:  # pinned on its last simulated value: simulate past it, then search again
                attempt(toward_refusal(response, further), delta)  # past a refusal: half way back from the level
                continue
            if any(near(v) and np.allclose(response.real[v][2], delta, rtol=0.05, atol=1e-9)
                   for v in response.real):
                break
            if not len(free) and response.levels_real and any(near(v) for v in response.points):
                break
            attempt(toward_refusal(response, theta), delta)
        # the final model: a simulated value as run, the nearest the interpolated optimum
        theta, chi2_at, _, delta = problem.best(response, response.bounds)
        is_near = at_optimum(response, effect, theta, chi2_at)
        near = [v for v in response.real if is_near(v)]
        if near:
            v = min(near, key=lambda x: abs(x - theta))
            mean, var, delta, _ = response.real[v]
        elif not len(free) and response.levels_real and any(is_near(v) for v in response.points):
            v = min(response.points, key=lambda x: abs(x - theta))
            (mean, var), delta = response.points[v], np.zeros(0)
        else:
            v = theta
            try:
                mean, var = run_at(effect, theta, delta, fixed, delta0, stage, response)
            except RunFailed as exc:  # fall back on the best value that did run
                exclude(response, effect, theta, exc)
                ran = {x: (m, w, d) for x, (m, w, d, _) in response.real.items()}
                off_mean, off_var = response.points[float(effect.off)]  # the model without it: a real run set
                ran.setdefault(float(effect.off), (off_mean, off_var, np.zeros(len(free))))
                if response.levels_real and not len(free):
                    ran.update({x: (m, w, np.zeros(0)) for x, (m, w) in response.points.items() if x not in ran})
                v = min(ran, key=lambda x: problem.chi2(ran[x][0], ran[x][1])[1])
                mean, var, delta = ran[v]
        chi2, dev = problem.chi2(mean, var)
        return _Fit(v, delta0 + delta if len(delta) else delta0, chi2, dev, mean, var)

    def interval(response: _Response, effect: Effect, chi2_min: float, dof: int, theta: float | None = None) -> list:
        """The values whose profile deviance is within max(1, χ²/dof) of its least (one standard uncertainty,
        scaled up where the fit leaves χ² above its dof) [unit of the parameter]: a grid of 801 values, each
        edge then found again on 101 values between the last grid value inside and the first outside (an
        interval narrower than the grid's step was one value wide, and could exclude the fitted value). ``theta``:
        the optimum, where the caller has it (else found here)."""
        lo, hi = response.bounds
        if theta is None:
            theta = problem.best(response, response.bounds)[0]
        grid = np.unique(np.concatenate([np.linspace(lo, hi, 801), response.values(), [theta]]))
        grid = grid[(grid >= lo) & (grid <= hi)]
        dev = problem.profile(response, grid, scaled=True)
        limit = dev.min() + max(1.0, chi2_min / max(dof, 1))
        inside = np.flatnonzero(dev <= limit)
        first, last = int(inside.min()), int(inside.max())
        edges = [_refined_edge(problem, response, grid, inner, outer, limit, scaled=True)
                 for inner, outer in ((first, first - 1), (last, last + 1))]
        return [min(edges), max(edges)]

    def kept_inside(effect: Effect, response: _Response, fit: _Fit, value_interval: list, delta0) -> _Fit:
        """The fit's simulated value, or, where it lies outside the interval of the optimum found with it (the last
        run, made when the evaluations ran out, moved the interpolated optimum away from itself: runs at nearby
        values scatter more than the replicates' spread between them), the simulated value inside that interval
        nearest the optimum; with none inside, the value as it is and a note that says so."""
        lo, hi = value_interval
        if lo <= fit.value <= hi:
            return fit
        theta = problem.best(response, response.bounds)[0]
        inside = [x for x in response.real if lo <= x <= hi]
        if not inside:
            notes.append(f"{effect.name}: the value kept, {fit.value:.4g} {effect.unit} (its last run), lies outside "
                         f"the interval {lo:.4g} .. {hi:.4g} of the optimum interpolated with it ({theta:.4g}), and no "
                         "simulated value lies inside: runs at nearby values scatter more than the replicates' spread")
            return fit
        x = min(inside, key=lambda v: abs(v - theta))
        mean, var, delta, _ = response.real[x]
        chi2, dev = problem.chi2(mean, var)
        notes.append(f"{effect.name}: its last run, at {fit.value:.4g} {effect.unit}, lies outside the interval "
                     f"{lo:.4g} .. {hi:.4g} of the optimum interpolated with it ({theta:.4g}); the simulated value "
                     f"inside it nearest the optimum, {x:.4g}, is kept (chi2 {fit.chi2:.4g} -> {chi2:.4g})")
        return _Fit(x, delta0 + delta if len(delta) else delta0, chi2, dev, mean, var)

    def evaluate(names: list, model, fixed: list, k_params: int, label: str) -> list:
        """Fit each named candidate with real runs on top of ``model`` (pred, var, bic, loo, delta)."""
        model_pred, model_var, model_bic, model_loo, model_delta = model
        fitted = []
        for name in names:
            effect = next(e for e in candidates if e.name == name)
            # on top of the model: its prediction and free step, the candidate's library pattern added (with free
            # parameters the null model is a point of its own, and their Jacobian is linearised about it); the first
            # candidates without free parameters: the library's levels as run
            on_top = bool(fixed) or len(free) > 0
            response = on_model(effect, model_pred, model_var) if on_top else responses[name]
            delta0 = model_delta if on_top else np.zeros(len(free))
            fit = fit_real(effect, response, fixed, delta0, f"fit-{label}{name}")
            dof = N - k_params
            bic = fit.deviance + k_params * math.log(N)
            span = effect.bounds[1] - effect.bounds[0]
            lo, hi = response.bounds
            value_interval = interval(response, effect, fit.chi2, dof)
            fit = kept_inside(effect, response, fit, value_interval, delta0)
            smooth = response.smooth()
            if smooth is not None:
                notes.append(f"{name}: its runs from {smooth.low:.4g} to {smooth.high:.4g} {effect.unit} "
                             f"({smooth.values} values) scatter about a quadratic in it by {smooth.scatter:.2f} of "
                             "their replicate noise (chi2/dof): the search, the leave-one-out error and the interval "
                             "read that quadratic"
                             + (f", the interval with the simulation noise scaled by {smooth.scatter:.2f}"
                                if smooth.scatter > 1.0 else ""))
            # the value a library level the fit did not run itself (the optimum within 3 % of it): its interval comes
            # from the straight lines to the neighbouring simulated values alone (the CI blade on the bed rule:
            # rolling resistance 0.25, interval 0.2374-0.2515, its truth 0.18; tools/BENCHMARKS.md 2026-12-24)
            on_level = (response.levels_real and fit.value != effect.off and fit.value in response.points
                        and fit.value not in response.real)
            if on_level:
                xs = response.values()
                k = xs.index(fit.value)
                beside = ", ".join(f"{xs[m]:.4g}" for m in (k - 1, k + 1) if 0 <= m < len(xs))
                notes.append(f"{name}: its value {fit.value:.4g} {effect.unit} is a level of the library (the "
                             "interpolated optimum lay within 3 % of it), so no run set of the fit lies nearer the "
                             f"optimum: its interval is read from the straight lines to the simulated values beside it "
                             f"({beside}) alone, narrower than the data allow where the response between them is not "
                             "straight; a run set inside the interval, or finer levels, would firm it")
            # a bound of the plausible range: within 2 % of its span; a limit of what runs (a refusal): where the
            # fit's interval reaches it (the data want more than can be run), not merely near it
            plausible_lo, plausible_hi = effect.bounds
            at_bound = (abs(fit.value - plausible_hi) <= 0.02 * span
                        or (abs(fit.value - plausible_lo) <= 0.02 * span and plausible_lo != effect.off)
                        or (hi < plausible_hi and value_interval[1] >= hi - 1e-6 * span)
                        or (lo > plausible_lo and lo != effect.off and value_interval[0] <= lo + 1e-6 * span))
            loo = problem.loo(response, response.bounds)
            reasons = []
            if bic - model_bic >= -bic_margin:
                reasons.append(f"ΔBIC {bic - model_bic:.1f} is not below -{bic_margin:g}")
            if not loo < loo_ratio * model_loo:
                reasons.append(f"leave-one-out error {loo:.2f} is not below {loo_ratio:g} x {model_loo:.2f}")
            if at_bound:
                reasons.append(f"its value runs to the bound of its plausible range {list(effect.bounds)}"
                               + (f" (or of the values whose runs did not fail, {[lo, hi]})"
                                  if (lo, hi) != tuple(effect.bounds) else ""))
            if fit.value == effect.off:
                reasons.append("its best value is the scene's own (no change)")
            fitted.append({"effect": name, "parameter": effect.parameter, "unit": effect.unit, "value": fit.value,
                           "interval": value_interval, "chi2": fit.chi2,
                           "chi2_per_dof": fit.chi2 / max(dof, 1), "bic": bic, "delta_bic": bic - model_bic,
                           "cross_validated_rmse": loo, "accepted": not reasons, "rejected_because": reasons,
                           "free_values": free_settings(fit.delta), "evaluations": len(response.real),
                           "on_library_level": bool(on_level),
                           "smoothed": None if smooth is None else {"over": [smooth.low, smooth.high],
                                                                    "values": smooth.values,
                                                                    "scatter": smooth.scatter},
                           "_fit": fit, "_response": response})
        fitted.sort(key=lambda f: f["bic"])
        return fitted

    def fitting_as_well(entry: dict) -> list:
        """Two effects that explain the data as well as the one added (``entry``, a fitted candidate, its model
        within the noise): the added effect A at :data:`COMBINATION_GRID` values between the scene's own and its
        fitted one (both excluded; its fit's response), each other candidate B's library pattern on top of it,
        fitted with the free parameters (interpolated, no runs). For each B, of A's values outside A's own interval
        where the pair's BIC is not strongly worse than A alone's (ΔBIC < ``bic_margin``, both interpolated) and B
        acts (not at its scene value), the one nearest the scene's own is reported: how far the data let A fall if
        B acts too, where that is material (:data:`COMBINATION_SHIFT`). A B that passes at no material shift but
        improves on the null model strongly by itself (its own first real fit's ΔBIC against it at most
        -``bic_margin``) is reported too, at the material value of A (A acting) where the pair's interpolated ΔBIC
        is least (``screen`` "closest"): where two effects interact their patterns do not add, and only runs can
        tell (LIGGGHTS-made data with cdt rolling friction and SJKR cohesion: no pair passed the interpolation, and
        runs found a line of pairs). Passed pairs come first, the larger shift of A first; then the closest, the
        least interpolated ΔBIC first. A pair whose switches cannot hold in one scene (rate and capillary: each
        zeroes the other's part) is not tried."""
        effect = next(e for e in candidates if e.name == entry["effect"])
        response = entry["_response"]
        lo, hi = entry["interval"]
        material, floor = _pair_shifts(effect, entry)
        _, chi2_1, dev1, _ = problem.best(response, response.bounds)
        switch_a = dict(effect.switch)
        values = np.linspace(effect.off, entry["value"], COMBINATION_GRID + 2)[1:-1]
        values = [float(v) for v in values if not (lo <= v <= hi) and abs(v - effect.off) >= floor]
        found = []
        for other in candidates:
            if other.name == effect.name or other.name not in responses:
                continue
            switch_b = dict(other.switch)
            if (effect.parameter in switch_b or other.parameter in switch_a
                    or any(switch_b[k] != v for k, v in switch_a.items() if k in switch_b)):
                continue
            passing, closest = [], []
            for theta_a in values:
                pred_a, var_a = response.at(theta_a)
                on_top = on_model(other, pred_a, var_a)
                theta_b, chi2_2, dev2, _ = problem.best(on_top, on_top.bounds)
                delta_bic = dev2 - dev1 + math.log(N)
                if abs(theta_b - other.off) <= optimum_tolerance(other, theta_b):
                    continue  # B does not act there
                if delta_bic < bic_margin:
                    passing.append((abs(theta_a - effect.off), theta_a, theta_b, chi2_2, delta_bic))
                if abs(theta_a - entry["value"]) >= material:
                    closest.append((delta_bic, theta_a, theta_b, chi2_2, delta_bic))
            strong = any(f["effect"] == other.name and f["delta_bic"] <= -bic_margin for f in first_fits)
            screen = "passed"
            if passing and abs(min(passing)[1] - entry["value"]) >= material:
                _, theta_a, theta_b, chi2_2, delta_bic = min(passing)
            elif strong and closest:  # explains the data by itself: only runs can tell whether the pair does
                _, theta_a, theta_b, chi2_2, delta_bic = min(closest)
                screen = "closest"
            else:
                continue  # no other explanation, or the two parameters' ordinary correlation
            found.append({"effects": [effect.name, other.name], "units": [effect.unit, other.unit],
                          "interpolated_pair": {"values": {effect.name: theta_a, other.name: theta_b}, "chi2": chi2_2,
                                                "single_chi2": chi2_1, "delta_bic": delta_bic},
                          "single_value": entry["value"], "single_interval": [lo, hi], "stage": "interpolated",
                          "screen": screen,
                          "separates_by": "; ".join(x for x in (effect.separates_by, other.separates_by) if x)
                          or "a test the two act on differently"})
        # passed pairs first, the larger shift of A first; then the closest, the least interpolated ΔBIC first
        found.sort(key=lambda c: (0, -abs(c["interpolated_pair"]["values"][effect.name] - entry["value"]))
                   if c["screen"] == "passed" else (1, c["interpolated_pair"]["delta_bic"]))
        return found

    added: list = []  # (effect, value)
    fits_report = []
    first_fits = []  # the first effect's fits, each against the null model
    model = (null_pred, null_var, bic_null, loo_null, null_delta)
    model_chi2, model_k = chi2_null, len(free)
    indistinguishable = []
    def adopt(entry: dict, k_params: int) -> tuple:
        """Add a fitted candidate to the model: (model, its chi2, its parameter count)."""
        added.append((next(e for e in candidates if e.name == entry["effect"]), entry["value"]))
        f = entry["_fit"]
        return (f.predicted, f.variance, entry["bic"], entry["cross_validated_rmse"], f.delta), entry["chi2"], k_params

    if not null_consistent:
        # the fit_top leading candidates, every other one whose interpolated ΔBIC is within bic_margin of the
        # best (the interpolation cannot tell them apart: real runs must), and every one whose interpolated optimum
        # is pinned on its outermost simulated value (its ΔBIC there is only a bound: soil friction's saturating
        # response ranked it fourth on data made with it, 2026-12-22)
        negative = [r for r in ranking if r["delta_bic"] < 0]
        leading = [r["effect"] for k, r in enumerate(negative)
                   if k < fit_top or r["delta_bic"] <= negative[0]["delta_bic"] + bic_margin or r.get("pinned")]
        fitted = evaluate(leading, model, [], len(free) + 1, "")
        fits_report.extend(fitted)
        first_fits.extend(fitted)  # against the null model (fitting_as_well reads their ΔBIC)
        best = _select(fitted, bic_margin)
        if best is not None:
            model, model_chi2, model_k = adopt(best, len(free) + 1)
            indistinguishable = _indistinguishable(best, fitted, problem, candidates, base_all, allq, Q,
                                                   replicates, separation, bic_margin, runs, conditions, replicas,
                                                   null_pred, N - len(free) - 1, alpha)
            if second_effect and not stats.consistent_with_noise(model_chi2, N - model_k, alpha=alpha):
                dev1 = best["bic"] - model_k * math.log(N)
                second = rank(model[0], model[1], dev1, model_chi2, N - model_k, exclude=(best["effect"],))
                lead2 = [r["effect"] for r in second if r["delta_bic"] < 0][:1]
                if lead2:
                    fitted2 = evaluate(lead2, model, list(added), model_k + 1, "second-")
                    fits_report.extend(fitted2)
                    b2 = _select(fitted2, bic_margin)
                    if b2 is not None:
                        model, model_chi2, model_k = adopt(b2, model_k + 1)
    model_pred, model_var, model_bic, model_loo, model_delta = model
    final_consistent = stats.consistent_with_noise(model_chi2, N - model_k, alpha=alpha)
    if added and final_consistent:
        verdict = "effect_added"
    elif not added and null_consistent:
        verdict = "nothing_to_add"
    else:
        verdict = "unexplained"
    held_rows = np.flatnonzero(data.holdout)
    held_mask = np.zeros_like(problem.mask)
    held_mask[held_rows] = np.isfinite(data.values[held_rows])

    def heldout_chi2(pred, var) -> float | None:
        """χ² of a prediction over the held-out points (kept out of every fit), None where there are none."""
        return float(problem.chi2(pred, var, held_mask)[0]) if held_mask.any() else None

    def pair_in_runs(single: dict, c: dict) -> dict | None:
        """A pair the interpolation found (``c``, from :func:`fitting_as_well`) judged by real runs (the free
        parameters at the added effect A's fit). At A's value in the interpolated pair, the pair is run at the other
        effect B's interpolated value; where that misses (the interpolation adds the two patterns as if the effects
        were independent), A alone is run there too and B fitted with real runs (:func:`fit_real`) on a response
        straight between the two run sets and, beyond them, B's library change from either. While a pair fits, A
        half way nearer its scene value and the same again (A alone run first, B's value its library change on
        it), ``combination_levels`` values of A at most. A pair fits where its real χ² is within the BIC margin of
        A alone's (ΔBIC < ``bic_margin``), B acts and A lies a material shift from its fit; the fitting pair with A
        nearest its scene value is returned (``c`` updated: ``values``, ``chi2``, ``delta_bic_real``, every pair
        run in ``tried``, why the search stopped in ``stopped``; with held-out conditions each run's χ² over them,
        ``heldout_chi2``, and A alone's, ``single_heldout_chi2``), else None and a note."""
        (a, b) = c["effects"]
        effect_a, effect_b = (next(e for e in candidates if e.name == n) for n in (a, b))
        fit1, theta1 = single["_fit"], single["value"]
        material, floor = _pair_shifts(effect_a, single)
        stage = f"combination-{a}-{b}"
        library_b, off_b = responses[b], float(effect_b.off)
        no_step = np.zeros(len(free))
        tried = []

        def judged(theta_a: float, theta_b: float, chi2: float, dev: float, how: str, delta, pred, var) -> dict:
            acts = (abs(theta_b - off_b) > optimum_tolerance(effect_b, theta_b)
                    and abs(theta_a - effect_a.off) >= floor * (1.0 - 1e-9))
            row = {"values": {a: float(theta_a), b: float(theta_b)}, "chi2": float(chi2),
                   "delta_bic_real": float(dev - fit1.deviance + math.log(N)), "how": how,
                   "free_values": free_settings(delta), "heldout_chi2": heldout_chi2(pred, var)}
            row["fits"] = bool(row["delta_bic_real"] < bic_margin and acts and abs(theta_a - theta1) >= material)
            tried.append(row)
            return row

        def run_set(pairs: list) -> tuple:
            settings = {**settings_of(scene, pairs), **free_settings(fit1.delta)}
            return (*mean_var(simulate(settings, stage)), settings)

        theta_a, theta_b = c["interpolated_pair"]["values"][a], c["interpolated_pair"]["values"][b]
        stopped = "levels"  # the levels ran out with a pair still fitting
        for level in range(combination_levels):
            alone = None
            try:
                if level:
                    theta_a = effect_a.off + 0.5 * (theta_a - effect_a.off)
                    if abs(theta_a - effect_a.off) < floor:  # A would hardly act: the pair is B alone
                        stopped = "floor"
                        break
                    alone = run_set([(effect_a, theta_a)])
                    on_top = on_model(effect_b, alone[0], alone[1])
                    guess = problem.best(on_top, on_top.bounds)[0]
                    if abs(guess - off_b) > optimum_tolerance(effect_b, guess):  # else B's last value
                        theta_b = guess
                pred, var, settings = run_set([(effect_a, theta_a), (effect_b, theta_b)])
                if judged(theta_a, theta_b, *problem.chi2(pred, var), "halved" if level else "interpolated",
                          fit1.delta, pred, var)["fits"]:
                    continue
                if alone is None:
                    alone = run_set([(effect_a, theta_a)])
            except RunFailed as exc:
                notes.append(f"{a} {theta_a:.4g} with {b} {theta_b:.4g}: runs failed ({str(exc)[:300]})")
                stopped = "runs failed"
                break
            # B's response at this value of A: straight between A alone and the pair, past either B's library change
            # from its own value there (the optimum is searched again between runs of this very pair, never on a
            # pattern the run set just contradicted)
            alone_mean, alone_var, alone_settings = alone
            side = math.copysign(1.0, theta_b - off_b)
            at_pair, at_off = library_b.at(theta_b), library_b.points[off_b]  # B's library there and at its own
            points = {}
            for v, (m, w) in library_b.points.items():
                if side * (v - theta_b) > 0:  # past the pair's value
                    points[v] = (pred + (m - at_pair[0]), np.maximum(var + (w - at_pair[1]), 0.0))
                elif side * (v - off_b) < 0:  # on the far side of B's own value
                    points[v] = (alone_mean + (m - at_off[0]), np.maximum(alone_var + (w - at_off[1]), 0.0))
            points[off_b], points[theta_b] = (alone_mean, alone_var), (pred, var)
            response = _Response(effect_b, points, {off_b: (alone_mean, alone_var, no_step, alone_settings),
                                                    theta_b: (pred, var, no_step, settings)},
                                 levels_real=False, bounds=library_b.bounds, replicates=replicates)
            fit = fit_real(effect_b, response, [(effect_a, theta_a)], fit1.delta, stage)
            if fit.value in (off_b, theta_b):  # the fit stayed on a run set judged already (or on A alone)
                stopped = "miss"
                break
            if not judged(theta_a, fit.value, fit.chi2, fit.deviance, "fitted", fit.delta, fit.predicted,
                          fit.variance)["fits"]:
                stopped = "miss"
                break
        fitting = [row for row in tried if row["fits"]]
        interpolated = c["interpolated_pair"]
        if not fitting:
            worse = c["screen"] == "passed" and any(row["delta_bic_real"] >= bic_margin for row in tried)
            screened = ("it fits as well as" if c["screen"] == "passed" else
                        f"its ΔBIC is the least of {a}'s values a material shift from its fit ({b} by itself "
                        "improving strongly on the model without effects), against")
            notes.append(f"{a} {interpolated['values'][a]:.4g} with {b} {interpolated['values'][b]:.4g}: interpolated, "
                         f"{screened} {a} {single['value']:.4g} alone (ΔBIC {interpolated['delta_bic']:+.1f}), "
                         f"but no pair of the two run fits as well as {a} alone (" + ("; ".join(
                             f"{row['values'][a]:.4g} with {row['values'][b]:.4g}, {row['how']}: chi2 "
                             f"{row['chi2']:.4g}, ΔBIC {row['delta_bic_real']:+.1f}" for row in tried) or "none ran")
                         + f"; {a} alone chi2 {single['chi2']:.4g})"
                         + (": the two effects do not add as their library patterns do" if worse else ""))
            return None
        kept = min(fitting, key=lambda row: abs(row["values"][a] - effect_a.off))
        c.update(values=kept["values"], chi2=kept["chi2"], single_chi2=single["chi2"],
                 delta_bic_real=kept["delta_bic_real"], stage="fitted", found_by=kept["how"],
                 free_values=kept["free_values"], tried=tried, stopped=stopped,
                 levels=combination_levels, heldout_chi2=kept["heldout_chi2"],
                 single_heldout_chi2=heldout_chi2(fit1.predicted, fit1.variance),
                 heldout_points=int(held_mask.sum()))
        return c

    combinations = []
    if len(added) == 1 and final_consistent and combination_levels > 0:
        single = next(f for f in fits_report if f["effect"] == added[0][0].name and f["value"] == added[0][1])
        screened = fitting_as_well(single)
        for c in screened[:COMBINATION_PAIRS]:
            found = pair_in_runs(single, c)
            if found is not None:
                combinations.append(found)
        if len(screened) > COMBINATION_PAIRS:
            notes.append(f"{len(screened) - COMBINATION_PAIRS} more pair(s) of {single['effect']} with another "
                         "candidate that the interpolation finds or that improves strongly by itself were not run "
                         "(COMBINATION_PAIRS "
                         f"{COMBINATION_PAIRS}; passed pairs first, then the least interpolated ΔBIC): "
                         + ", ".join(c["effects"][1] for c in screened[COMBINATION_PAIRS:]))
        for c in combinations:
            (a, b), (ua, ub) = c["effects"], c["units"]
            notes.append(
                f"{a} {c['single_value']:.4g}{'' if ua == '-' else ' ' + ua} fits the data, but so does {a} "
                + ("as far as " if c["stopped"] not in ("levels", "floor") else "")
                + f"{c['values'][a]:.4g} with {b} {c['values'][b]:.4g}{'' if ub == '-' else ' ' + ub} "
                f"(real runs at that pair: chi2 {c['chi2']:.4g} against {c['single_chi2']:.4g} alone, ΔBIC "
                f"{c['delta_bic_real']:+.1f}: "
                + ("better by strong evidence, not added because the one effect already fits within the noise"
                   if c["delta_bic_real"] <= -bic_margin else "not strongly worse")
                + f"): the data cannot tell the one effect from "
                f"the two, and {a}'s value holds only if it acts alone (its interval {c['single_interval'][0]:.4g} "
                f".. {c['single_interval'][1]:.4g} leaves that value out)"
                + (f"; a pair still fitted at the search's last of {c['levels']} values of {a}, so {a} may fall further"
                   if c["stopped"] == "levels" else "")
                + (f"; a pair still fitted where {a} keeps {COMBINATION_SHIFT:.0%} of its change, the search's floor "
                   "(below it the pair is the other effect alone)" if c["stopped"] == "floor" else "")
                + (f"; on the {c['heldout_points']} held-out point{'' if c['heldout_points'] == 1 else 's'} (in no "
                   f"fit) chi2 {c['single_heldout_chi2']:.4g} "
                   f"with {a} alone against {c['heldout_chi2']:.4g} with the pair"
                   if c["heldout_chi2"] is not None else "")
                + f"; to tell: {c['separates_by']}")
    consistent_ranges = []
    if verdict == "nothing_to_add":
        consistent_ranges = _consistent_ranges([(e, on_model(e, null_pred, null_var)) for e in candidates], problem)
        left_open = [c for c in consistent_ranges if c["open"]]
        if left_open:
            notes.append("the data do not demand an effect, and they do not exclude, at a level of the library: "
                         + "; ".join(
                f"{c['effect']} {c['consistent'][0]:.4g} – {c['consistent'][1]:.4g}"
                + ("" if c["unit"] == "-" else f" {c['unit']}")
                + (" (or more: nothing past it was simulated)" if c["upper_edge"] == "last simulated value" else "")
                + (f" (to tell: {c['separates_by']})" if c["separates_by"] else "") for c in left_open))
    u = problem.u(model_var)
    residual_fit = np.where(problem.mask, (data.values - model_pred) / u, np.nan)
    structure = stats.residual_structure(residual_fit, conditions, data.factors, Q) if verdict == "unexplained" else []
    if verdict == "unexplained":
        trend = next((e for e in structure if e["follows"] != "offset" and e["r2"] >= 0.5), None)
        offset = next((e for e in structure if e["follows"] == "offset" and abs(e["t"]) >= 3.0), None)
        parts = []
        if trend:
            parts.append(f"it follows {trend['follows']} ({'rising' if trend['slope_sign'] > 0 else 'falling'} with "
                         f"it: R² {trend['r2']:.2f} of the scatter of {trend['quantity']} about its mean)")
        if offset:
            parts.append(f"{'on ' if trend else 'it is '}an offset of {offset['mean_residual']:.1f} standard "
                         f"uncertainties in {offset['quantity']} (t = {offset['t']:.1f})")
        notes.append(f"the residual left is above noise (chi2/dof {model_chi2 / max(N - model_k, 1):.2f}); "
                     + (" ".join(parts) if parts else "it follows no single factor") + "; no candidate of the "
                     "library explains it" + (" fully" if added else ""))

    # parameters of the final model
    finite = [j for j in range(len(Q)) if math.isfinite(offset_sd[j]) and offset_sd[j] > 0.0]
    if finite and (common_offset or added):
        offsets = ", ".join(f"{Q[j]} by {100 * offset_sd[j]:.1f} % sd over the beds" for j in finite)
        where = (f"{len(sets)} run sets): the mean of {replicates} beds carries that / sqrt({replicates}) into every "
                 "prediction alike, ")
        notes.append("the replicate beds run above or below one another at every condition alike (" + offsets
                     + ", the runs' independent errors taken out; " + where
                     + ("a common offset that chi2, the BIC and the intervals include (the measured data's own offset, "
                        "that of their beds if engine-made, they do not)" if common_offset else
                        "which the intervals, taking the conditions' errors as independent, leave out: it moves a "
                        "parameter that scales every force by more than its interval says (and so do the measured "
                        "data's own beds, if the data are engine-made; --common-offset takes the loop's part in)"))
    parameters = {}
    for effect, value in added:
        fit = next(f for f in fits_report if f["effect"] == effect.name and f["value"] == value)
        parameters[effect.parameter] = {"effect": effect.name, "value": value, "unit": effect.unit,
                                        "interval": fit["interval"]}
    # the free parameters' 68 % intervals: linearised about the final model (the Jacobian as the iteration left it),
    # scaled up by chi2/dof where the fit leaves more than its dof, the added effects held at their values
    free_sd = (np.sqrt(np.maximum(np.diag(problem.free_covariance(model_pred, model_var)), 0.0)
                       * max(1.0, model_chi2 / max(N - model_k, 1))) if len(free) else np.zeros(0))
    for p, d, sd in zip(free, model_delta, free_sd):
        value = free_values[p] + float(d)
        parameters[p] = {"effect": "free", "value": value, "unit": _unit(p),
                         "interval": [value - float(sd), value + float(sd)] if math.isfinite(sd) else None,
                         "was": free_values[p]}
    final_settings = {**settings_of(scene, added), **free_settings(model_delta)}
    from ..sweep.plan import scene_for

    calibrated = scene_for(scene, final_settings)
    notes.extend(formulation_notes(verdict, calibrated))
    notes.extend(library_part_notes(added, scene))
    notes.extend(f"{effect.name}: {effect.assumes}" for effect, _ in added if effect.assumes)

    rows = data.fitted
    mask_fit = problem.mask
    def chi2_of(pred, var, mask) -> dict:  # per quantity, with the common offset (the problem's covariance)
        return {q: problem.chi2(pred, var, mask & (np.arange(len(Q)) == j)[None, :])[0] for j, q in enumerate(Q)}

    u_shown, u_base_shown = u, problem.u(v_base)  # a point's standard uncertainty, its common part included
    before = stats.errors(np.where(mask_fit, data.values, np.nan), y_base, u_base_shown, Q,
                          chi2=chi2_of(y_base, v_base, mask_fit))
    after = stats.errors(np.where(mask_fit, data.values, np.nan), model_pred, u_shown, Q, parameters=model_k,
                         chi2=chi2_of(model_pred, model_var, mask_fit))
    heldout = {}
    if len(held_rows):
        heldout = {"rows": [int(i) for i in held_rows],
                   "before": stats.errors(np.where(held_mask, data.values, np.nan), y_base, u_base_shown, Q,
                                          chi2=chi2_of(y_base, v_base, held_mask)),
                   "after": stats.errors(np.where(held_mask, data.values, np.nan), model_pred, u_shown, Q,
                                         chi2=chi2_of(model_pred, model_var, held_mask))}
    cross = {"null_model_rmse": loo_null, "final_model_rmse": model_loo,
             "what": "leave-one-condition-out RMS of the whitened error (1 = at the noise)"}
    ranking_out = [dict(r) for r in ranking]
    for f in fits_report:
        ranking_out.append({k: v for k, v in f.items() if not k.startswith("_")} | {"stage": "fitted"})
    design = {"factors": data.factors, "conditions": conditions, "quantities": Q, "points": N,
              "holdout_rows": [int(i) for i in held_rows], "effects_considered": [e.name for e in candidates],
              "free": list(free), "free_steps": steps, "chi2_before": chi2_before, "chi2_null": chi2_null,
              "dof_null": dof_null, "p_null": stats.chi2_sf(chi2_null, dof_null),
              "chi2_final": model_chi2, "dof_final": N - model_k, "p_final": stats.chi2_sf(model_chi2, N - model_k),
              "alpha": alpha, "bic_margin": bic_margin, "loo_ratio": loo_ratio, "separation": separation,
              "source": data.source, "scene": scene.name}
    result = Calibration(
        verdict=verdict, chosen_effect=added[0][0].name if added else None,
        effects_added=[e.name for e, _ in added], parameters=parameters, ranking=ranking_out,
        indistinguishable=indistinguishable, before=before, after=after, heldout=heldout, cross_validated=cross,
        noise=noise, residual_structure=structure[:6], runs=len(runs.runs_used), runs_made=runs.runs_made,
        wall_s=time.perf_counter() - start, dem_wall_s=runs.wall_time(), notes=notes, design=design, folder=out,
        calibrated_scene=calibrated, consistent_ranges=consistent_ranges, combinations=combinations,
        tables={"measured": data.values, "u": u_shown, "u_before": u_base_shown, "before": y_base, "after": model_pred,
                "null": null_pred, "rows": rows})
    result.mohr_coulomb_tests = [m for m in (_mohr_coulomb(data, y_base, model_pred, test) for test in
                                             ("shear", "triaxial")) if m] if lab else []
    result.mohr_coulomb = result.mohr_coulomb_tests[0] if result.mohr_coulomb_tests else {}
    for mc in result.mohr_coulomb_tests:
        after = mc["after"]
        if not (abs(after["cohesion_error [-]"]) > 0.1 or abs(after["friction_angle_error [-]"]) > 0.1):
            continue
        measured, strength = mc["measured"], mc["strength"]
        sd = noise.get(strength, {}).get("simulation_sd_of_mean")
        stresses = "confining pressures" if mc["test"] == "triaxial" else "normal stresses"
        off_c = (f"{100 * after['cohesion_error [-]']:.0f} %" if math.isfinite(after["cohesion_error [-]"])
                 else f"{after['cohesion_error [Pa]']:.3g} Pa")
        result.notes.append(
            f"Mohr-Coulomb line of the final model: c {after['cohesion [Pa]']:.4g} Pa, phi "
            f"{after['friction_angle [deg]']:.3g} deg, against the measured c {measured['cohesion [Pa]']:.4g} Pa, "
            f"phi {measured['friction_angle [deg]']:.3g} deg (off by {off_c} and "
            f"{after['friction_angle_error [deg]']:.2g} deg): the {strength} values it was fitted to do not pin c "
            f"and phi on this design" + (f" (simulation sd of a condition's mean {sd:.3g} Pa)" if sd else "")
            + f"; more {stresses}, more replicates or a larger sample would")
    from .report import write_report

    write_report(result, data, scene, plots=plots)
    result.wall_s = time.perf_counter() - start
    return result


# tangential parts whose dashpot always acts, and cohesion parts whose friction cap is the spring's force alone: the
# pairing whose cohesive vertical force parts from LIGGGHTS' (docs/effects/tangential.md)
_DASHPOT_ALWAYS = ("history", "history_compressive")
_CAP_BY_SPRING = ("sjkr_reduce_off", "sjkr2_reduce_off")


def formulation_notes(verdict: str, model: Scene) -> list:
    """What the report says about the final model's contact-law formulation where the residual is left
    unexplained: beside SJKR cohesion under LIGGGHTS' friction cap, a tangential dashpot that always acts
    (``history``) gives a cohesive vertical force about a quarter above LIGGGHTS' own rule (``history_stick``) on
    the same start states (tools/BENCHMARKS.md, 2026-12-24), a difference no effect of the library stands for."""
    if verdict != "unexplained" or model.contact.tangential not in _DASHPOT_ALWAYS:
        return []
    if not any(part in _CAP_BY_SPRING for part in model.contact.cohesion.split(",")):
        return []
    return [f"the model's tangential part is '{model.contact.tangential}' (the dashpot always) beside SJKR cohesion "
            "with friction capped by the spring's force: LIGGGHTS' own rule, 'history_stick' (the dashpot while "
            "sticking only), gives a vertical force about a quarter lower on the same start states "
            "(docs/effects/tangential.md); where the data come from LIGGGHTS or a code with its rule, set "
            "contact.tangential = history_stick in the scene and calibrate again"]


def library_part_notes(added: list, scene: Scene) -> list:
    """What the report says of an added effect whose contact part the library chose (the scene had another, or none,
    of that kind): its fitted value is that part's parameter, and data made with another formulation of the effect
    have their own value in that formulation. LIGGGHTS' constant-torque rolling friction (``cdt``) 0.2 on the CI blade
    was named rolling resistance and fitted at 0.149 as the library's ``epsd2``, at 0.212 with LIGGGHTS' own form
    declared in the scene (``constant_torque_liggghts``; tools/BENCHMARKS.md, 2026-12-24).
    ``added``: (effect, value) pairs; ``scene``: the scene the loop was given."""
    from ..contact.registry import KINDS, parts_of

    kinds = {f"contact.{k.name}": k.name for k in KINDS}  # (a switch also holds settings, e.g. surface tension)
    notes = []
    for effect, value in added:
        for path, part in effect.switch:
            kind = kinds.get(path)
            if kind is None or part in str(getattr(scene.contact, kind)).split(","):
                continue
            others = [name for name in parts_of(kind) if name != part]
            unit = "" if effect.unit == "-" else f" {effect.unit}"
            notes.append(f"{effect.name}: {value:.4g}{unit} is {effect.parameter} of the {kind} part '{part}', which "
                         f"the library adds where the scene has {getattr(scene.contact, kind)!r}; data made with "
                         f"another formulation of the effect (the {kind} parts {', '.join(others)}, or another code's) "
                         f"have their own value in it: declare that part in the scene (contact.{kind}, with "
                         f"{effect.parameter} left at the scene's {effect.off:g}) and calibrate again to get it")
    return notes


def _select(fitted: list, bic_margin: float) -> dict | None:
    """The accepted fit to adopt: of those whose BIC is within ``bic_margin`` of the lowest accepted one (BIC
    gives no strong evidence between them), the one with the smallest leave-one-condition-out error (the other
    criterion of step 4); None if none is accepted. (The CI blade's data made with soil friction 0.2: the soil-tool
    friction fitted at ΔBIC -150, LOO 0.92, soil friction at -149, LOO 0.72; BIC alone took the wrong one.)"""
    accepted = [f for f in fitted if f["accepted"]]
    if not accepted:
        return None
    lowest = min(f["bic"] for f in accepted)
    tied = [f for f in accepted if f["bic"] <= lowest + bic_margin]
    return min(tied, key=lambda f: (f["cross_validated_rmse"], f["bic"]))


def _refined_edge(problem: _Problem, response: _Response, grid: np.ndarray, inner: int, outer: int,
                  limit: float, scaled: bool = False) -> float:
    """An edge of a set of parameter values whose profile deviance is within ``limit``, found again on 101 values
    between ``grid[inner]`` (the last grid value inside) and ``grid[outer]`` (the first outside; none past the grid's
    end: the edge is ``grid[inner]``) [unit of the parameter]."""
    if not 0 <= outer < len(grid):
        return float(grid[inner])
    fine = np.linspace(grid[inner], grid[outer], 101)
    return float(fine[np.flatnonzero(problem.profile(response, fine, scaled=scaled) <= limit).max()])


def _consistent_ranges(pairs: list, problem: _Problem) -> list:
    """What data the model as given already fits leave open: for each (effect, its response on that model), the
    values of its parameter whose deviance stays within :data:`CONSISTENT_DEVIANCE` of the model as given (the
    free parameters refitted at each value), the connected range about the scene's own value, searched over the
    simulated values only (the interpolation is not extrapolated; a grid of 801 values, each edge found again on 101
    between its neighbours) [unit of the parameter]. Each edge says what
    stops it: ``data`` (the deviance rises past the limit there), ``last simulated value`` (the range may go on:
    nothing beyond was simulated, or its runs were refused) or ``plausible range``. ``open``: the range holds one
    of the effect's own levels (a value the library calls a real effect), so these data neither demand nor exclude
    it; ``separates_by``: the test that would."""
    out = []
    for e, response in pairs:
        low, high = response.bounds
        xs = [v for v in response.values() if low <= v <= high]
        if len(xs) < 2 or not xs[0] <= e.off <= xs[-1]:
            continue
        grid = np.unique(np.concatenate([np.linspace(xs[0], xs[-1], 801), xs, [float(e.off)]]))
        dev = problem.profile(response, grid)
        k0 = int(np.flatnonzero(grid == float(e.off))[0])
        limit = dev[k0] + CONSISTENT_DEVIANCE
        k_lo, k_hi = k0, k0
        while k_lo > 0 and dev[k_lo - 1] <= limit:
            k_lo -= 1
        while k_hi < len(grid) - 1 and dev[k_hi + 1] <= limit:
            k_hi += 1

        def stop(k: int, plausible: float) -> str:
            if 0 < k < len(grid) - 1:
                return "data"
            return "plausible range" if grid[k] == plausible else "last simulated value"

        lo = _refined_edge(problem, response, grid, k_lo, k_lo - 1, limit)
        hi = _refined_edge(problem, response, grid, k_hi, k_hi + 1, limit)
        out.append({"effect": e.name, "parameter": e.parameter, "unit": e.unit, "scene_value": float(e.off),
                    "consistent": [lo, hi], "lower_edge": stop(k_lo, e.bounds[0]),
                    "upper_edge": stop(k_hi, e.bounds[1]),
                    "open": any(lo <= v <= hi for v in map(float, e.levels) if v != e.off),
                    "separates_by": e.separates_by})
    return out


def _mohr_coulomb(data: MeasuredData, before: np.ndarray, after: np.ndarray, test: str = "shear") -> dict:
    """Lab data of the lab test ``test`` ("shear", "triaxial") at two or more stresses: the Mohr-Coulomb c [Pa] and
    phi [deg] of the measured points and of the model's predictions before and after, and the errors (fitted rows of
    that test; {} where the data have fewer). Direct shear tests: the line through the peak shear stresses against
    the normal stress (``shear_strength``); triaxial tests: the envelope of the peak Mohr circles
    (``peak_axial_stress``, or ``peak_deviator_stress`` + sigma_3, against the confining pressure). ``test`` says
    which, ``stress``/``strength`` name what was fitted."""
    from ..lab.mohr_coulomb import fit_mohr_coulomb, fit_mohr_coulomb_triaxial

    if test == "shear" and "lab.normal_stress" in data.factors and "shear_strength" in data.quantities:
        stress, column, offset = "lab.normal_stress", "shear_strength", False
    elif test == "triaxial" and "lab.confining_pressure" in data.factors and "peak_axial_stress" in data.quantities:
        stress, column, offset = "lab.confining_pressure", "peak_axial_stress", False
    elif test == "triaxial" and "lab.confining_pressure" in data.factors and "peak_deviator_stress" in data.quantities:
        stress, column, offset = "lab.confining_pressure", "peak_deviator_stress", True
    else:
        return {}
    j = data.quantities.index(column)
    # rows of this test where the measured value and both models' predictions exist (a failed run gives NaN)
    rows = [r for r in data.fitted if stress in data.conditions[r] and np.isfinite(data.values[r, j])
            and np.isfinite(before[r, j]) and np.isfinite(after[r, j])]
    sigma = np.array([float(data.conditions[r][stress]) for r in rows])
    if len(np.unique(sigma)) < 2:
        return {}
    fit_line = fit_mohr_coulomb if test == "shear" else fit_mohr_coulomb_triaxial
    out = {"test": test, "stress": stress, "strength": column}
    for name, y in (("measured", data.values[rows, j]), ("before", before[rows, j]), ("after", after[rows, j])):
        try:
            fit = fit_line(sigma, y + sigma if offset else y)
        except ValueError as exc:  # e.g. triaxial peaks whose sigma_1 does not rise faster than sigma_3
            out[name] = {"cohesion [Pa]": math.nan, "friction_angle [deg]": math.nan, "error": str(exc)}
            continue
        out[name] = {"cohesion [Pa]": fit.cohesion, "friction_angle [deg]": fit.friction_angle}
        if name == "measured":
            out[name]["cohesion_se [Pa]"] = fit.cohesion_se
    c, phi = out["measured"]["cohesion [Pa]"], out["measured"]["friction_angle [deg]"]
    # a relative error of c only where the measured c is one: above its standard error and a thousandth of the
    # strengths (a cohesionless soil's fitted c is round-off, and "off by 70 %" of 1e-10 Pa says nothing)
    se = out["measured"].get("cohesion_se [Pa]", math.nan)  # NaN from two stresses (no scatter to judge it by)
    c_floor = max(se if math.isfinite(se) else 0.0, 1e-3 * float(np.mean(np.abs(data.values[rows, j]))))
    for name in ("before", "after"):
        e = out[name]
        e["cohesion_error [Pa]"] = e["cohesion [Pa]"] - c
        e["cohesion_error [-]"] = (e["cohesion [Pa]"] - c) / abs(c) if abs(c) > c_floor else math.nan
        e["friction_angle_error [deg]"] = e["friction_angle [deg]"] - phi
        e["friction_angle_error [-]"] = (e["friction_angle [deg]"] - phi) / abs(phi) if phi else math.nan
    return out


def _unit(path: str) -> str:
    from ..sweep.plan import unit_of

    return unit_of(path)


def _indistinguishable(best, fitted, problem, candidates, base_all, allq, Q, replicates, separation, bic_margin,
                       runs, conditions, replicas, null_pred, dof, alpha) -> list:
    """The fitted candidates the data cannot tell from ``best``, each with the measurement that would: their
    predictions within ``separation`` combined standard uncertainties of the chosen one's, or their BIC within
    ``bic_margin``, or both fits consistent with noise (``dof``, ``alpha``) with patterns (each model's change
    from ``null_pred``, whitened) whose cosine is at least :data:`PARALLEL_COSINE`."""
    out = []
    fa = best["_fit"]
    for other in fitted:
        if other is best:
            continue
        fb = other["_fit"]
        u = problem.u(0.5 * (fa.variance + fb.variance))
        apart = float(np.sqrt(np.sum(((fa.predicted - fb.predicted) / u)[problem.mask] ** 2)))
        dbic = other["bic"] - best["bic"]
        pa, pb = ((fa.predicted - null_pred) / u)[problem.mask], ((fb.predicted - null_pred) / u)[problem.mask]
        cosine = float(pa @ pb / max(np.linalg.norm(pa) * np.linalg.norm(pb), 1e-300))
        both_fit = (stats.consistent_with_noise(fb.chi2, dof, alpha=alpha)
                    and stats.consistent_with_noise(fa.chi2, dof, alpha=alpha))
        if apart >= separation and dbic >= bic_margin and not (both_fit and cosine >= PARALLEL_COSINE):
            continue
        # the unmeasured quantity whose predictions differ most (in replicate noise of a mean)
        a = next(e for e in candidates if e.name == best["effect"])
        b = next(e for e in candidates if e.name == other["effect"])
        seps = []
        var = base_all.var(axis=1, ddof=1).mean(axis=0)
        sa = _all_quantities(best, runs, conditions, replicas, allq)
        sb = _all_quantities(other, runs, conditions, replicas, allq)
        if sa is not None and sb is not None:
            for j, q in enumerate(allq):
                if q in Q or not np.isfinite(var[j]) or var[j] <= 0:
                    continue
                d = (sa[:, j] - sb[:, j]) / np.sqrt(2.0 * var[j] / replicates)
                if np.all(np.isfinite(d)):
                    seps.append((float(np.sqrt(np.sum(d**2))), q))
        seps.sort(reverse=True)
        measure = None
        if seps and seps[0][0] >= separation:
            measure = (f"measure {seps[0][1]} ({QUANTITIES[seps[0][1]][2]}): the two models' predictions of it differ "
                       f"by {seps[0][0]:.1f} standard uncertainties over this design")
        out.append({"effects": [best["effect"], other["effect"]], "delta_bic": dbic, "prediction_separation": apart,
                    "pattern_cosine": cosine, "both_fit_the_noise": bool(both_fit),
                    "separating_measurement": measure, "separating_test": [a.separates_by, b.separates_by],
                    "values": {best["effect"]: best["value"], other["effect"]: other["value"]}})
    return out


def _all_quantities(fit_row, runs: RunCache, conditions, replicas, allq):
    """Every simulated quantity (C, all quantities) of a fitted candidate's final run set (cached)."""
    response = fit_row["_response"]
    value = fit_row["value"]
    if value in response.real:
        settings = response.real[value][3]
    else:
        effect = response.effect
        settings = settings_of(runs.scene, [(effect, value)])
    return runs.means(conditions, replicas, allq, settings, "quantities").mean(axis=1)
