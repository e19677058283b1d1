"""Mohr-Coulomb fits by weighted least squares, with their covariance: tau = c + sigma_n tan(phi) of direct shear
tests (:func:`fit_mohr_coulomb`) and the envelope of triaxial tests' peak Mohr circles
(:func:`fit_mohr_coulomb_triaxial`, sigma_1 against sigma_3).

With the design matrix X = [1, sigma_i], weights w_i = 1 / s_i^2 (s_i the standard deviation of
tau_i [Pa]; unit weights when not given), the estimate is b = (X^T W X)^-1 X^T W tau and its
covariance

* with given s_i (absolute weights): Cov(b) = (X^T W X)^-1;
* with unit or relative weights: Cov(b) = s^2 (X^T W X)^-1, s^2 = sum w_i r_i^2 / (n - 2)
  the residual variance (the textbook standard errors of a straight-line fit; needs n > 2).

c = b_0 [Pa] and phi = atan(b_1) [deg], with se(phi) = se(b_1) / (1 + b_1^2) (delta method) in
degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MohrCoulombFit", "fit_mohr_coulomb", "fit_mohr_coulomb_triaxial"]


@dataclass(frozen=True)
class MohrCoulombFit:
    cohesion: float          # c [Pa]
    cohesion_se: float       # standard error of c [Pa]
    friction_angle: float    # phi [deg]
    friction_angle_se: float  # standard error of phi [deg]
    slope: float             # tan(phi) [-]
    covariance: np.ndarray   # (2, 2) covariance of (c [Pa], tan phi [-])
    points: int

    def as_dict(self) -> dict:
        return {"cohesion [Pa]": self.cohesion, "cohesion_se [Pa]": self.cohesion_se,
                "friction_angle [deg]": self.friction_angle, "friction_angle_se [deg]": self.friction_angle_se,
                "points": self.points}


def _line_fit(x, y, sigma, pairs: str, abscissae: str) -> tuple[np.ndarray, np.ndarray]:
    """(b, Cov(b)) of the weighted least-squares line y = b_0 + b_1 x (the module docstring's estimate and
    covariance); ``pairs`` and ``abscissae`` name the points and the x values in the messages."""
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.shape != y.shape or len(x) < 2:
        raise ValueError(f"the Mohr-Coulomb fit needs at least two {pairs} pairs of equal length")
    if np.ptp(x) == 0.0:
        raise ValueError(f"the Mohr-Coulomb fit needs at least two different {abscissae}")
    if sigma is not None:
        s = np.asarray(sigma, dtype=np.float64).ravel()
        if s.shape != x.shape or not (s > 0).all():
            raise ValueError("sigma must hold one positive standard deviation [Pa] per point")
        w = 1.0 / s ** 2
    else:
        w = np.ones_like(x)
    X = np.stack([np.ones_like(x), x], axis=1)
    normal = X.T @ (w[:, None] * X)
    inverse = np.linalg.inv(normal)
    b = inverse @ (X.T @ (w * y))
    if sigma is not None:
        cov = inverse
    elif len(x) > 2:
        r = y - X @ b
        cov = inverse * float(np.sum(w * r ** 2) / (len(x) - 2))
    else:
        cov = np.full((2, 2), np.nan)  # two points, no residual: no standard error
    return b, cov


def _fit(cohesion: float, slope: float, cov: np.ndarray, points: int) -> MohrCoulombFit:
    """The MohrCoulombFit of c [Pa], tan phi [-] and their covariance."""
    se = np.sqrt(np.diag(cov)) if np.isfinite(cov).all() else np.full(2, math.nan)
    return MohrCoulombFit(cohesion=float(cohesion), cohesion_se=float(se[0]),
                          friction_angle=math.degrees(math.atan(slope)),
                          friction_angle_se=math.degrees(float(se[1]) / (1.0 + slope ** 2)),
                          slope=float(slope), covariance=cov, points=points)


def fit_mohr_coulomb(normal_stress, shear_strength, sigma=None) -> MohrCoulombFit:
    """Fit c and phi to (sigma_n [Pa], tau_peak [Pa]); ``sigma``: standard deviations of tau [Pa] (absolute weights)."""
    b, cov = _line_fit(normal_stress, shear_strength, sigma, "(normal stress, shear strength)", "normal stresses")
    return _fit(b[0], b[1], cov, len(np.ravel(normal_stress)))


def fit_mohr_coulomb_triaxial(confining_pressure, axial_stress, sigma=None) -> MohrCoulombFit:
    """Fit c and phi to triaxial peaks (sigma_3 [Pa], sigma_1 at the peak [Pa]): the envelope of their Mohr circles.

    Mohr-Coulomb in principal stresses: sigma_1 = N sigma_3 + 2 c sqrt(N), N = (1 + sin phi) / (1 - sin phi)
    = tan^2(45 deg + phi / 2) (e.g. Labuz & Zang 2012, Rock Mech. Rock Eng. 45:975). The line a + N sigma_3 is
    fitted to sigma_1 by :func:`_line_fit` (``sigma``: standard deviations of sigma_1 [Pa]): sigma_3 is the
    controlled variable, so the noise of the peaks is in sigma_1 alone (in the t-s form, t = (sigma_1 -
    sigma_3) / 2 against s = (sigma_1 + sigma_3) / 2, both coordinates carry it). Then

        sin phi = (N - 1) / (N + 1),   tan phi = (N - 1) / (2 sqrt N),   c = a / (2 sqrt N)

    with the covariance of (c, tan phi) J Cov(a, N) J^T (delta method), J = [[1 / (2 sqrt N), -a / (4 N^1.5)],
    [0, (N + 1) / (4 N^1.5)]]; se(phi) = se(tan phi) / (1 + tan^2 phi) as for the shear fit.
    """
    b, cov = _line_fit(confining_pressure, axial_stress, sigma, "(confining pressure, axial stress)",
                        "confining pressures")
    a, n = float(b[0]), float(b[1])
    if not n > 1.0:
        raise ValueError(f"the triaxial peaks give sigma_1 / sigma_3 slope N = {n:.4g} <= 1: no friction angle "
                         "(sigma_1 must rise faster than sigma_3)")
    root = math.sqrt(n)
    jacobian = np.array([[1.0 / (2.0 * root), -a / (4.0 * n * root)], [0.0, (n + 1.0) / (4.0 * n * root)]])
    return _fit(a / (2.0 * root), (n - 1.0) / (2.0 * root), jacobian @ cov @ jacobian.T,
                len(np.ravel(confining_pressure)))
