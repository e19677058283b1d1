"""The target search of ``warpdem lab calibrate`` on a noisy analytic stand-in for the shear box (no DEM).

    PYTHONPATH=. python tools/lab_search_noise.py [--trials 400]

An evaluation of the real search is a Mohr-Coulomb fit of a few noisy shear tests: its c and phi carry a
sampling error (80 mm box, 2 seeds x 4 stresses: c se 1.5-3 kPa of a 12 kPa target, phi se 1-2 deg; docs/lab.md).
Here the response is known: phi = 30.8 + 19.5 (mu - 0.5) - 8 (mu - 0.5)^2 + 3 ln(k / k0) [deg] and
c = 8000 (k / k0)^3 (1 + 0.5 (mu - 0.5)) [Pa] (k0 = 3.12e6 J/m^3; the 80 mm box's first evaluations, and SJKR's
pull-off beside Hertz growing as k^3), each evaluation's values drawn about it with standard errors se_c, se_phi.
For each noise level and each way of choosing the result (the evaluation of the smallest errors of its own, or of
the smallest errors smoothed by the local model over its nearest evaluations: ``search_targets(smoothed=...)``),
the *true* largest error of the targets at the result over many trials: its median, 90th percentile, the share
within 10 % (issue 14's acceptance 3), and the evaluations used. One JSON line a case.

Tried on it and not adopted (tools/BENCHMARKS.md, 2026-12-24 evening): a trust region (the centre kept at the best
evaluation, the step cap halved after a step that made it worse), central differences in the first set, and a stop
judged on the smoothed errors: none was clearly better. The stand-in draws each evaluation's noise afresh; the
real search shares its samples between evaluations (common random numbers), so part of its noise is a common
offset that no choice of result removes (docs/lab.md, "Why the verification misses").
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from warpdem.lab.targets import FREE_PARAMETERS, Evaluation, search_targets

TARGETS = {"c": 12056.0, "phi": 39.0}
K0 = 3.12e6


def response(mu: float, k: float) -> dict:
    """The stand-in's noise-free c [Pa] and phi [deg] at friction mu [-] and cohesion energy density k [J/m^3]."""
    d = mu - 0.5
    return {"c": 8000.0 * (k / K0) ** 3 * (1.0 + 0.5 * d),
            "phi": 30.8 + 19.5 * d - 8.0 * d * d + 3.0 * math.log(k / K0)}


def trial(seed: int, se_c: float, se_phi: float, smoothed: bool, max_evaluations: int, tolerance: float):
    rng = np.random.default_rng(seed)
    free = [FREE_PARAMETERS["soil.friction"], FREE_PARAMETERS["soil.cohesion_energy_density"]]

    def evaluate(params, purpose):
        v = response(params["soil.friction"], params["soil.cohesion_energy_density"])
        drawn = {"c": v["c"] + rng.normal() * se_c, "phi": v["phi"] + rng.normal() * se_phi}
        return Evaluation(parameters=params, values=drawn, standard_errors={"c": se_c, "phi": se_phi},
                          errors={k: (drawn[k] - t) / t for k, t in TARGETS.items()}, tests=[], wall_s=0.0,
                          purpose=purpose)

    evals, best, _, _ = search_targets(evaluate, TARGETS, free, {"soil.friction": 0.5,
                                                                 "soil.cohesion_energy_density": K0},
                                       tolerance=tolerance, max_evaluations=max_evaluations, smoothed=smoothed)
    p = evals[best].parameters
    v = response(p["soil.friction"], p["soil.cohesion_energy_density"])
    return max(abs(v[k] - t) / t for k, t in TARGETS.items()), len(evals)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--max-evaluations", type=int, default=8)
    ap.add_argument("--tolerance", type=float, default=0.05)
    args = ap.parse_args()
    # noise-free; 4 seeds of the 80 mm box (the 2-seed errors / sqrt 2); 2 seeds
    for se_c, se_phi in ((0.0, 0.0), (1800.0, 1.06), (2500.0, 1.5)):
        for smoothed in (False, True):
            res = [trial(s, se_c, se_phi, smoothed, args.max_evaluations, args.tolerance) for s in range(args.trials)]
            worst = np.array([r[0] for r in res])
            used = np.array([r[1] for r in res])
            print(json.dumps({"se_c": se_c, "se_phi": se_phi, "smoothed": smoothed, "trials": args.trials,
                              "max_evaluations": args.max_evaluations, "tolerance": args.tolerance,
                              "median_true_error": round(float(np.median(worst)), 4),
                              "p90_true_error": round(float(np.percentile(worst, 90)), 4),
                              "within_10pct": round(float(np.mean(worst <= 0.10)), 3),
                              "evaluations": round(float(used.mean()), 2)}))


if __name__ == "__main__":
    main()
