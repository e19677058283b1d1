"""The sweep's outputs: ``sweep.csv`` (one row a run), one PNG per measure against each factor, and
``sweep.usda`` (every run as a variant of one variant set, for flipping between runs in a viewer).

Header of sweep.csv: ``run``, each factor as ``PATH [UNIT]``, each measure as ``NAME [UNIT]``
(:data:`warpdem.sweep.measures.MEASURES`), then ``status`` (``done``, ``failed`` or ``pending``),
``error``, ``device``, ``wall_time [s]`` (of the run; in a batch its share, the batch's wall time / the batch's runs), ``batch`` (the number of runs
that shared its simulation as batched worlds: 1 for a run alone, warpdem.scene.batch), ``bed`` (the key of
its settled bed) and ``folder`` (the run's folder, relative to the sweep's). Numbers are written with all their digits (repr).
"""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path

from ..scene.files import atomic_export_layer, atomic_write_text
from .measures import MEASURES, NOT_PLOTTED
from .plan import _text, unit_of

__all__ = ["TAIL", "header", "write_table", "read_table", "write_plots", "write_sweep_stage", "column_key"]

TAIL = {"status": None, "error": None, "device": None, "wall_time": "s", "batch": None, "bed": None, "folder": None}
_UNIT = re.compile(r"^(.*) \[([^\]]*)\]$")


def _column(name: str, unit: str | None) -> str:
    return name if unit is None else f"{name} [{unit}]"


def header(factors: list) -> list[str]:
    """The columns of sweep.csv for these factors."""
    return (["run"] + [_column(f, unit_of(f)) for f in factors] + [_column(m, u) for m, u in MEASURES.items()]
            + [_column(k, u) for k, u in TAIL.items()])


def column_key(column: str) -> str:
    """The row key of a column: its name less the ``[unit]``."""
    m = _UNIT.match(column)
    return m.group(1) if m else column


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else repr(value))
    if isinstance(value, tuple):
        return _text(value)
    return str(value)


def write_table(path, factors: list, rows: list[dict]) -> Path:
    """Write sweep.csv atomically: ``rows`` (dicts keyed by factor path, measure name and TAIL key)."""
    columns = header(factors)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in sorted(rows, key=lambda r: int(r["run"])):
        writer.writerow([_cell(row.get(column_key(c))) for c in columns])
    atomic_write_text(path, buffer.getvalue())
    return Path(path)


def read_table(path) -> tuple[list[str], list[dict]]:
    """The columns of a sweep.csv and its rows as dicts of text keyed by :func:`column_key`."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        columns = next(reader)
        rows = [{column_key(c): v for c, v in zip(columns, line)} for line in reader]
    return columns, rows


def _number(text):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def write_plots(folder, factors: list, rows: list[dict]) -> list[Path]:
    """One PNG per measure against each factor (``plots/MEASURE__FACTOR.png``), one line per level of the
    other factors, from the ``done`` rows; means carry their standard error as error bars. A measure
    with no finite value, or a factor with one level, is left out."""
    done = [r for r in rows if r.get("status") == "done"]
    if not done or not factors:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=90)  # one figure, cleared for each plot (faster)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.13, top=0.92)
    for factor in factors:
        levels = sorted({str(r[factor]) for r in done}, key=lambda v: (_number(v) is None, _number(v) or 0.0, v))
        if len(levels) < 2:
            continue
        numeric = all(_number(v) is not None for v in levels)
        others = [f for f in factors if f != factor]
        for measure, unit in MEASURES.items():
            if measure in NOT_PLOTTED or not any(_number(r.get(measure)) is not None for r in done):
                continue
            ax.clear()
            groups: dict = {}
            for r in done:
                groups.setdefault(tuple(str(r[o]) for o in others), []).append(r)
            for key, members in sorted(groups.items()):
                members.sort(key=lambda r: levels.index(str(r[factor])))
                x = [_number(r[factor]) if numeric else levels.index(str(r[factor])) for r in members]
                y = [_number(r.get(measure)) for r in members]
                y = [math.nan if v is None else v for v in y]
                label = ", ".join(f"{o} = {k}" for o, k in zip(others, key)) or None
                if measure.endswith("_mean"):
                    se = [_number(r.get(measure[:-5] + "_se")) or 0.0 for r in members]
                    ax.errorbar(x, y, yerr=se, marker="o", capsize=3, label=label)
                else:
                    ax.plot(x, y, marker="o", label=label)
            if not numeric:
                ax.set_xticks(range(len(levels)), levels)
            ax.set_xlabel(f"{factor} [{unit_of(factor)}]")
            ax.set_ylabel(f"{measure} [{unit}]")
            ax.set_title(f"{measure} against {factor}")
            if others:
                ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
            path = folder / f"{measure}__{re.sub(r'[^A-Za-z0-9_]+', '_', factor)}.png"
            fig.savefig(path)
            out.append(path)
    plt.close(fig)
    return out


def write_sweep_stage(path, factors: list, rows: list[dict]) -> Path:
    """``sweep.usda``: ``/Sweep`` references each done run's result.usda in a variant of the variant set
    ``run`` (variant ``run_NNN``, its conditions in the variant's customData); the first is selected."""
    from pxr import Sdf, Usd

    path = Path(path)
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.comment = "warpdem sweep: every run is a variant of /Sweep's variant set 'run'"
    prim = Sdf.CreatePrimInLayer(layer, "/Sweep")
    prim.specifier = Sdf.SpecifierDef
    prim.typeName = "Xform"
    layer.defaultPrim = "Sweep"
    variant_set = Sdf.VariantSetSpec(prim, "run")
    names = []
    end, fps = 0.0, None
    for row in sorted(rows, key=lambda r: int(r["run"])):
        result = path.parent / str(row.get("folder", "")) / "result.usda"
        if row.get("status") != "done" or not result.exists():
            continue
        name = f"run_{int(row['run']):03d}"
        variant = Sdf.VariantSpec(variant_set, name)
        variant.primSpec.referenceList.Prepend(Sdf.Reference(str(Path(row["folder"]) / "result.usda")))
        variant.primSpec.customData = {"conditions": {f: _cell(row[f]) for f in factors},
                                       "draught_mean_N": _cell(row.get("draught_mean"))}
        names.append(name)
        run_layer = Sdf.Layer.FindOrOpen(str(result))
        if run_layer is not None:
            end = max(end, run_layer.endTimeCode)
            fps = fps or run_layer.timeCodesPerSecond
    prim.variantSetNameList.Prepend("run")
    if names:
        prim.variantSelections["run"] = names[0]
    layer.startTimeCode, layer.endTimeCode = 0.0, end
    if fps:
        layer.timeCodesPerSecond = layer.framesPerSecond = fps
    atomic_export_layer(layer, path)
    Usd.Stage.Open(str(path))  # fails loudly if the stage does not compose
    return path
