"""Engine-made measured data: what a soil bin would measure if the soil had a given effect, made by
warpdem itself with that effect switched on, plus noise at a stated level.

Used to check the loop (does it find an effect it was not told about, on this design?) before a test
campaign is planned, and by the tests. The data's realisations are the tool at lateral offsets that
the loop's own replicates never use (beds settled from seeds 100 and on), so data and model do not
share their noise.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..scene.tree import Scene
from .effects import library, settings_of
from .measured import QUANTITIES, UNITS, MeasuredData
from .runs import RunCache, replicate_settings
from .stats import noise_model

__all__ = ["engine_made_data", "write_measured", "full_design"]


def full_design(levels: dict) -> list[dict]:
    """Every combination of factor levels (path -> list of values [SI]), the last path varying fastest."""
    import itertools

    paths = list(levels)
    return [dict(zip(paths, combo)) for combo in itertools.product(*(levels[p] for p in paths))]


def engine_made_data(scene: Scene, conditions: list, cache, *, effects: dict | None = None, settings: dict | None = None,
                     actual=None, quantities=("draught", "vertical"), relative_noise: float = 0.03,
                     realisations: int = 2, seed: int = 0, device: str = "cpu", workers: int = 0,
                     progress=None) -> MeasuredData:
    """Measured data made by the engine.

    Args:
        scene: The scene the loop will be given (without the effect).
        conditions: The tested conditions (path -> value [SI]).
        cache: Run cache folder (the loop's own cache may be used: the keys differ).
        effects: Effect name -> value switched on in the data (names of :func:`library`).
        settings: Further scene settings (path -> value) of the data, e.g. an effect outside the library
            (``tools.blade.geometry.thickness``).
        actual: A function of a declared condition giving the condition actually run (e.g. a tool that ran
            at half the declared speed); the data keep the declared conditions.
        quantities: Measured quantities.
        relative_noise: Standard deviation of the Gaussian noise added to each value, as a fraction of it.
        realisations: Realisations averaged per condition (beds the loop's replicates never use).
        seed: Seed of the added noise.

    Returns:
        :class:`MeasuredData` whose ``sd`` states the total uncertainty: the added noise and the spread
        of the realisations' mean (their variance modelled over the conditions, :func:`stats.noise_model`).
    """
    by_name = {e.name: e for e in library(scene)}
    pairs = [(by_name[n], float(v)) for n, v in (effects or {}).items()]
    extra = {**settings_of(scene, pairs), **(settings or {})}
    # realisations the loop's replicates never use: beds of seeds 100 on, or shifts beyond the loop's
    replicas = replicate_settings(scene, realisations, first=100 if scene.bed.kind != "file" else 7)
    runs = RunCache(scene, Path(cache), device=device, workers=workers, progress=progress)
    ran = [actual(dict(c)) for c in conditions] if actual is not None else conditions
    values = runs.means(ran, replicas, list(quantities), extra, "synthetic")
    mean = values.mean(axis=1)
    # the realisations' variance as the loop models its own (one relative sd or the pooled variance)
    var = (noise_model(mean, values.var(axis=1, ddof=1))[0] if realisations > 1
           else np.zeros((len(conditions), len(quantities))))
    rng = np.random.default_rng(seed)
    noisy = mean + rng.normal(size=mean.shape) * relative_noise * np.abs(mean)
    sd = np.sqrt((relative_noise * np.abs(mean)) ** 2 + var / max(realisations, 1))
    return MeasuredData(factors=sorted({p for c in conditions for p in c}), conditions=[dict(c) for c in conditions],
                        quantities=list(quantities), values=noisy, sd=sd, holdout=np.zeros(len(conditions), bool),
                        source=f"engine-made ({', '.join(f'{k}={v:g}' for k, v in (effects or {}).items()) or 'no effect'}"
                               f"{', ' + ', '.join(f'{k}={v}' for k, v in (settings or {}).items()) if settings else ''}"
                               f"{', conditions run other than declared' if actual is not None else ''}"
                               f", noise {100 * relative_noise:g} %)",
                        sd_given=[True] * len(quantities))


def write_measured(path, data: MeasuredData) -> Path:
    """Write ``data`` as a measured-data CSV (SI units; see :mod:`warpdem.calibration.measured`): a condition a row
    does not set (a lab file's other test's stress) and a value a row has not (NaN) as empty cells."""
    from ..lab.conditions import is_lab_path, lab_unit
    from ..sweep.plan import unit_of

    path = Path(path)
    header = list(data.factors)
    units = [lab_unit(f) if is_lab_path(f) else unit_of(f) for f in data.factors]
    for q in data.quantities:
        header += [q, q + "_sd"]
        units += [QUANTITIES[q][1]] * 2
    assert all(u in UNITS for u in units), units
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"# {data.source}"])
        w.writerow(header)
        w.writerow(units)
        for i, c in enumerate(data.conditions):
            row = [repr(c[f]) if isinstance(c.get(f), float) else c.get(f, "") for f in data.factors]
            for j in range(len(data.quantities)):
                measured = math.isfinite(float(data.values[i, j]))
                row += ([repr(float(data.values[i, j])), repr(float(data.sd[i, j]))] if measured else ["", ""])
            w.writerow(row)
    return path
