"""Measured data for the calibration loop: a CSV of tested conditions and the quantities measured there.

Layout (one row a tested condition)::

    tool.depth,tool.geometry.rake_deg,tool.speed,draught,draught_sd,vertical,vertical_sd
    mm,deg,km/h,N,N,N,N
    20,30,3.6,6.1,0.6,2.2,0.5
    ...

- Row 1: column names. A name that is a scene parameter path (:func:`warpdem.scene.get_parameter`)
  is a **condition**; a name of a measure (:data:`QUANTITIES`: ``draught``, ``vertical``, ``side`` or
  another measure of a run, e.g. ``loosening``) is a **measured quantity**; ``<quantity>_sd`` is the
  standard uncertainty of that quantity in that row; ``holdout`` (0/1) keeps a row out of every fit
  (it is only predicted, for the held-out error).
- Row 2: the unit of each column (:data:`UNITS`; ``-`` for none). Units are checked against the scene
  schema's unit of the path, or the measure's, and converted to SI.
- Lines starting with ``#`` are comments.

Lab tests (:mod:`warpdem.lab.conditions`) are data too: a ``lab.normal_stress`` condition column and
shear measures (``shear_strength``, the peak shear stress, with ``shear_strength_sd``) make each row one
direct shear test of the scene's soil, not a tool run; a ``lab.confining_pressure`` column and triaxial measures
(``peak_deviator_stress``, ``peak_axial_stress``, ``youngs_modulus``, ...) one triaxial test. One test a file.

Every problem (unknown column, wrong unit, a value that is not a number, a missing value) is
reported at once, naming the row (as the file counts lines) and the column, before any run starts.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from ..lab.conditions import (LAB_MEASURES, LabConditionError, check_lab, is_lab_path, lab_test_of, lab_unit,
                              measures_of_test)
from ..scene.tree import Scene, SceneError

__all__ = ["MeasuredData", "MeasuredDataError", "read_measured", "QUANTITIES", "UNITS", "convert",
           "measure_key", "measured_from_rows", "is_lab_data"]


# unit text -> (dimension, factor to SI); one table for every unit the calibration reads
UNITS = {
    "-": ("-", 1.0), "1": ("-", 1.0), "%": ("-", 0.01),
    "m": ("m", 1.0), "cm": ("m", 0.01), "mm": ("m", 0.001),
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 0.001), "cm/s": ("m/s", 0.01), "km/h": ("m/s", 1.0 / 3.6),
    "s": ("s", 1.0), "ms": ("s", 0.001),
    "deg": ("deg", 1.0), "rad": ("deg", 180.0 / math.pi),
    "N": ("N", 1.0), "kN": ("N", 1000.0),
    "Pa": ("Pa", 1.0), "kPa": ("Pa", 1000.0), "MPa": ("Pa", 1.0e6),
    "J/m^3": ("J/m^3", 1.0), "kJ/m^3": ("J/m^3", 1000.0),
    "kg/m^3": ("kg/m^3", 1.0), "g/cm^3": ("kg/m^3", 1000.0),
    "N/m": ("N/m", 1.0), "Pa s": ("Pa s", 1.0), "J": ("J", 1.0),
}

# the measured quantities the loop compares (name -> (key of the sweep's measures, SI unit, what it is))
QUANTITIES = {
    "draught": ("draught_mean", "N", "mean draught force over the travel window"),
    "vertical": ("vertical_mean", "N", "mean vertical force over the travel window"),
    "side": ("side_mean", "N", "mean side force over the travel window"),
    "draught_peak": ("draught_peak", "N", "peak draught force"),
    "draught_work": ("draught_work", "J", "work done against the draught"),
    "loosening": ("loosening", "-", "porosity increase in the tilled zone"),
    "porosity_after": ("porosity_after", "-", "porosity of the tilled zone after the pass"),
    "surface_rise_max": ("surface_rise_max", "m", "highest rise of the soil surface"),
    "furrow_depth": ("furrow_depth", "m", "deepest furrow within the tool's width"),
    "forward_movement_depth": ("forward_movement_depth", "m", "depth below the tool of forward soil movement"),
    "displacement_mean": ("displacement_mean", "m", "mean displacement of the soil in the tool's path"),
}
# the lab tests' measures (warpdem.lab.conditions; conditions lab.normal_stress or lab.confining_pressure, ...)
QUANTITIES.update({name: (name, unit, what) for name, (unit, what) in LAB_MEASURES.items()})

_SCENE_DIMENSION = {"m": "m", "m/s": "m/s", "s": "s", "deg": "deg", "-": "-", "kg/m^3": "kg/m^3", "Pa": "Pa",
                    "N/m": "N/m", "J/m^3": "J/m^3", "Pa s": "Pa s"}


def measure_key(quantity: str) -> str:
    """The key of a quantity in a run's measures (``draught`` -> ``draught_mean``)."""
    return QUANTITIES[quantity][0]


def convert(value: float, unit: str) -> float:
    """``value`` given in ``unit`` in SI (``convert(20, "mm")`` = 0.02)."""
    return value * UNITS[unit][1]


class MeasuredDataError(SceneError):
    """Measured data that cannot be used: ``problems`` names each row and column."""

    def __init__(self, problems_: list[str], source: str = "measured data"):
        super().__init__(problems_, source=source)


@dataclasses.dataclass
class MeasuredData:
    """Tested conditions and what was measured there, in SI.

    Attributes:
        factors: Condition columns (scene parameter paths), in file order.
        conditions: One dict a row: path -> value [SI of the path].
        quantities: Measured quantity names (keys of :data:`QUANTITIES`).
        values: (rows, quantities) measured values [SI of each quantity]; NaN where a row has none.
        sd: (rows, quantities) standard uncertainties [same units]; 0 where the file gives none.
        holdout: (rows,) True for rows kept out of every fit.
        source: Where the data came from (a path, or "table").
        sd_given: Per quantity, whether the file gave its uncertainty.
    """

    factors: list
    conditions: list
    quantities: list
    values: np.ndarray
    sd: np.ndarray
    holdout: np.ndarray
    source: str = "table"
    sd_given: list = dataclasses.field(default_factory=list)

    def __len__(self) -> int:
        return len(self.conditions)

    @property
    def fitted(self) -> np.ndarray:
        """Row indices used for fitting (not held out)."""
        return np.flatnonzero(~self.holdout)

    def units(self) -> dict:
        """SI unit of each quantity."""
        return {q: QUANTITIES[q][1] for q in self.quantities}


def _path_unit(scene: Scene, path: str) -> str | None:
    """The SI unit text of a condition path: a scene parameter's or a lab test's (:data:`~warpdem.lab.conditions.LAB_PARAMETERS`);
    None if it is neither."""
    from ..sweep.plan import _current, unit_of

    if is_lab_path(path):
        return lab_unit(path)
    try:
        _current(scene, path)
    except (KeyError, TypeError):
        return None
    return unit_of(path)


def measured_from_rows(scene: Scene, header: list, units: list, rows: list, *, source: str = "table",
                       line_numbers: list | None = None) -> MeasuredData:
    """Measured data from a header, a units row and text rows (what :func:`read_measured` reads).

    Raises:
        MeasuredDataError: every problem, each naming its row (file line) and column.
    """
    found: list[str] = []
    header = [h.strip() for h in header]
    units = [u.strip() for u in units] + [""] * (len(header) - len(units))
    kinds = {}
    for col, (name, unit) in enumerate(zip(header, units)):
        where = f"column {col + 1} '{name}'"
        if not name:
            found.append(f"{where}: empty column name")
            continue
        if header.count(name) > 1 and header.index(name) != col:
            found.append(f"{where}: column named twice")
            continue
        if name == "holdout":
            kinds[col] = ("holdout", None)
            continue
        base = name[:-3] if name.endswith("_sd") else name
        if base in QUANTITIES:
            want = QUANTITIES[base][1]
        else:
            want = _path_unit(scene, name)
            if want is None:
                found.append(f"{where}: neither a measured quantity ({', '.join(QUANTITIES)}, each with an optional "
                             f"_sd column) nor a parameter path of scene '{scene.name}' (e.g. tool.depth, tool.speed, "
                             "tool.geometry.rake_deg, or a lab test's lab.normal_stress or lab.confining_pressure)")
                continue
        if unit not in UNITS:
            found.append(f"{where}: unit '{unit}' (row 2) is not one of {', '.join(UNITS)}")
            continue
        if UNITS[unit][0] != _SCENE_DIMENSION.get(want, want):
            found.append(f"{where}: unit '{unit}' is a unit of {UNITS[unit][0]}, but {name} is in {want}")
            continue
        kinds[col] = ("sd" if name.endswith("_sd") else ("quantity" if base in QUANTITIES else "condition"), unit)
    factors = [header[c] for c, (k, _) in kinds.items() if k == "condition"]
    quantities = [header[c] for c, (k, _) in kinds.items() if k == "quantity"]
    for c, (k, _) in kinds.items():
        if k == "sd" and header[c][:-3] not in quantities:
            found.append(f"column {c + 1} '{header[c]}': an uncertainty without its quantity column '{header[c][:-3]}'")
    if not factors:
        found.append("no condition column (a scene parameter path such as tool.depth)")
    if not quantities:
        found.append(f"no measured quantity column (one of {', '.join(QUANTITIES)})")
    if not rows:
        found.append("no data rows (row 1 is the header, row 2 the units)")
    if found:
        raise MeasuredDataError(found, source=source)

    from ..sweep.plan import _current, coerce

    conditions, values, sds, holdout = [], [], [], []
    q_index = {q: i for i, q in enumerate(quantities)}
    for r, row in enumerate(rows):
        line = line_numbers[r] if line_numbers else 3 + r
        if len(row) != len(header):
            found.append(f"row {line}: {len(row)} values for {len(header)} columns")
            continue
        condition, value, sd, hold = {}, [math.nan] * len(quantities), [0.0] * len(quantities), False
        for c, (kind, unit) in kinds.items():
            text = row[c].strip()
            where = f"row {line}, column '{header[c]}'"
            if kind == "holdout":
                if text not in ("", "0", "1", "true", "false"):
                    found.append(f"{where}: '{text}' is not 0 or 1")
                hold = text in ("1", "true")
                continue
            if text == "" and (kind != "condition" or is_lab_path(header[c])):
                continue  # a quantity not measured in this row, a lab setting left at its default
            try:
                number = float(text)
            except ValueError:
                like = _current(scene, header[c]) if kind == "condition" else 0.0
                if kind == "condition" and isinstance(like, str):
                    condition[header[c]] = text
                    continue
                found.append(f"{where}: '{text}' is not a number")
                continue
            if not math.isfinite(number):
                found.append(f"{where}: '{text}' is not finite")
                continue
            if kind == "condition" and is_lab_path(header[c]):
                condition[header[c]] = int(number) if header[c] == "lab.seed" else convert(number, unit)
            elif kind == "condition":
                like = _current(scene, header[c])
                try:
                    condition[header[c]] = coerce(repr(convert(number, unit)), like, header[c]) \
                        if not isinstance(like, (int, np.integer)) or isinstance(like, bool) else int(number)
                except ValueError as exc:
                    found.append(f"{where}: {exc}")
            elif kind == "quantity":
                value[q_index[header[c]]] = convert(number, unit)
            else:
                if number < 0:
                    found.append(f"{where}: an uncertainty must be >= 0")
                sd[q_index[header[c][:-3]]] = convert(number, unit)
        if all(math.isnan(v) for v in value):
            found.append(f"row {line}: no measured value")
        conditions.append(condition)
        values.append(value)
        sds.append(sd)
        holdout.append(hold)
    if found:
        raise MeasuredDataError(found, source=source)
    sd_given = [any(header[c] == q + "_sd" for c in kinds) for q in quantities]
    data = MeasuredData(factors, conditions, quantities, np.array(values, float), np.array(sds, float),
                        np.array(holdout, bool), source=source, sd_given=sd_given)
    if not len(data.fitted):
        raise MeasuredDataError(["every row is held out: nothing left to fit"], source=source)
    _check_conditions(scene, data)
    return data


def _check_conditions(scene: Scene, data: MeasuredData) -> None:
    """Every row's condition must make a valid scene (the sweep plan's checks: travel, placement, ranges);
    lab rows a valid lab test, with lab measures only (a row is a lab test or a tool run, not both)."""
    from ..sweep.plan import PlanError, plan_of

    from .runs import with_travel

    lab = is_lab_data(data)
    found = []
    if lab:
        tool_q = [q for q in data.quantities if q not in LAB_MEASURES]
        if tool_q:
            found.append(f"columns {', '.join(tool_q)}: tool-run quantities beside lab conditions "
                         f"({', '.join(f for f in data.factors if is_lab_path(f))}): give lab tests and tool runs "
                         "as two data files")
        for r, c in enumerate(data.conditions):
            try:
                check_lab(c)
            except LabConditionError as exc:
                found.append(f"data row {r + 1}: {exc}")
        for r, c in enumerate(data.conditions):  # a row's values must be measures of its own test
            try:
                kind = lab_test_of(c)
            except LabConditionError:
                continue  # said above
            own = measures_of_test(kind)
            other = [q for j, q in enumerate(data.quantities) if q not in own and math.isfinite(data.values[r, j])]
            if other:
                found.append(f"data row {r + 1}, columns {', '.join(other)}: not measures of the "
                             f"{'direct shear' if kind == 'shear' else 'triaxial'} test the row describes (its "
                             f"measures: {', '.join(own)}; leave the other test's columns empty in its rows)")
    else:
        lab_q = [q for q in data.quantities if q in LAB_MEASURES]
        if lab_q:
            found.append(f"columns {', '.join(lab_q)}: lab measures need the lab test's conditions "
                         "(a lab.normal_stress column for direct shear tests, a lab.confining_pressure column for "
                         "triaxial tests)")
    if found:
        raise MeasuredDataError(found, source=data.source)
    rows = [with_travel(scene, {k: v for k, v in c.items() if not is_lab_path(k)}) for c in data.conditions]
    if not any(rows):
        return
    factors = sorted({k for r in rows for k in r})
    try:
        plan_of(scene, factors, [{f: r.get(f, _default(scene, f)) for f in factors} for r in rows])
    except PlanError as exc:
        raise MeasuredDataError([p.replace("run ", "data row ", 1) for p in exc.problems], source=data.source) from None


def is_lab_data(data: MeasuredData) -> bool:
    """Whether the data are lab tests (a ``lab.*`` condition column)."""
    return any(is_lab_path(f) for f in data.factors)


def _default(scene: Scene, path: str):
    from ..sweep.plan import _current

    return _current(scene, path)


def read_measured(path, scene: Scene) -> MeasuredData:
    """The measured data of a CSV file (see the module docstring), checked against ``scene``.

    Raises:
        MeasuredDataError: the file is missing or unreadable, or any row/column problem.
    """
    path = Path(path)
    if not path.is_file():
        raise MeasuredDataError([f"{path}: no such file"], source=str(path))
    with path.open(newline="") as f:
        lines = [(i + 1, row) for i, row in enumerate(csv.reader(f))]
    lines = [(n, row) for n, row in lines if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row)]
    if len(lines) < 2:
        raise MeasuredDataError([f"{path}: needs a header row, a units row and data rows"], source=str(path))
    (_, header), (_, units) = lines[0], lines[1]
    body = lines[2:]
    return measured_from_rows(scene, header, units, [row for _, row in body], source=str(path),
                              line_numbers=[n for n, _ in body])
