"""The calibration report: ``report.json`` (every number), ``report.md`` (for people), PNGs (measured
against simulated before and after, the residual against each factor, the candidates' ranking) and
``calibrated.usda`` (the scene with the added effect and fitted parameters, for ``warpdem run``).

Each file is written whole to a temporary name and renamed, so a stopped run leaves no half file.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from ..lab.conditions import is_lab_path

__all__ = ["write_report"]


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _clean(value):
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, Path):
        return str(value)
    return value


def write_report(result, data, scene, *, plots: bool = True) -> None:
    """Write report.json, report.md, calibrated.usda, calibrated_soil.usda (the soil's material with its
    fitted values and the contact parts they assume, for other scenes to reference) and the PNGs of
    ``result`` into ``result.folder``."""
    from ..scene.usd import calibrated_with, save_scene, write_material

    folder = Path(result.folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp_scene = folder / f"calibrated.usda.tmp{os.getpid()}.usda"
    save_scene(result.calibrated_scene, tmp_scene)
    os.replace(tmp_scene, folder / "calibrated.usda")
    calibrated = result.calibrated_scene
    write_material(folder / "calibrated_soil.usda", calibrated.soil, calibrated.contact,
                   source=f"warpdem calibrate of scene '{scene.name}': verdict {result.verdict}")
    pngs = _plots(result, data, folder) if plots else []
    payload = _clean(result.as_dict())
    payload["plots"] = [p.name for p in pngs]
    payload["calibrated_scene"] = "calibrated.usda"
    payload["calibrated_material"] = {"file": "calibrated_soil.usda", "material": calibrated.soil.name,
                                      "contact_parts": calibrated_with(calibrated.contact)}
    if calibrated.profile.active:  # a scene's prim, not the material's: say where it is
        payload["calibrated_material"]["profile"] = (
            "the soil's cohesion rises with depth (profile.cohesion_gradient "
            f"{calibrated.profile.cohesion_gradient:.4g} "
            "J/m^3 per m): the Profile prim of calibrated.usda, not part of the material file; a scene referencing "
            "the material needs that prim too")
    _atomic_text(folder / "report.json", json.dumps(payload, indent=2))
    _atomic_text(folder / "report.md", _markdown(payload, pngs))


def _fmt(v, digits=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _scaled(v, factor: float):
    """v x factor, None where v is None (a NaN in report.json)."""
    return None if v is None else factor * v


def _markdown(r: dict, pngs: list) -> str:
    d = r["design"]
    lines = [f"# Calibration of scene '{d.get('scene', '?')}' against {d['source']}", ""]
    verdict = {"effect_added": "an effect was added and the error is at the noise level",
               "nothing_to_add": "the model as given is consistent with the data within the noise",
               "unexplained": "the residual is above the noise and no candidate of the library explains it"}
    lines.append(f"**Verdict: `{r['verdict']}`** — {verdict[r['verdict']]}.")
    if r["effects_added"]:
        lines.append(f"Effects added: {', '.join(r['effects_added'])}.")
    for c in r.get("combinations") or []:
        lines.append(f"**{c['effects'][0]} alone or with {c['effects'][1]}**: the data fit both (see \"Two effects "
                     f"that fit as well\"); {c['effects'][0]}'s value holds only if it acts alone.")
    for i in r["indistinguishable"]:
        lines.append(f"**The data cannot tell {i['effects'][0]} from {i['effects'][1]}** on this design (see "
                     "\"Indistinguishable\"): the choice between them is not supported; the measurement named there "
                     "would settle it.")
    lines += ["", f"{d['points']} measured points ({len(d['conditions'])} conditions × {', '.join(d['quantities'])}); "
              f"χ² {d['chi2_before']:.1f} before"
              + (f", {d['chi2_null']:.1f} with the free parameters refitted" if d["free"] else "")
              + f" (p = {_fmt(d['p_null'])}), {d['chi2_final']:.1f} after (dof {d['dof_final']}, p = {_fmt(d['p_final'])}). "
              f"{r['runs']} DEM runs used ({r['runs_made']} made here), {r['wall_s']:.0f} s.", ""]
    if r["parameters"]:
        lines += ["## Parameters", "", "| parameter | effect | value | unit | 68 % interval |", "|---|---|---|---|---|"]
        for p, v in r["parameters"].items():
            iv = v.get("interval")
            lines.append(f"| `{p}` | {v['effect']} | {_fmt(v['value'], 4)} | {v['unit']} | "
                         f"{'–' if not iv else f'{_fmt(iv[0])} – {_fmt(iv[1])}'} |")
        lines.append("")
    lines += ["## Error before and after", "", "| quantity | MAPE before [%] | after [%] | RMSE before | after | "
              "bias before | after | χ²/dof before | after |", "|---|---|---|---|---|---|---|---|---|"]
    for q in d["quantities"]:
        b, a = r["before"].get(q, {}), r["after"].get(q, {})
        lines.append(f"| {q} | {_fmt(b.get('mape_pct'))} | {_fmt(a.get('mape_pct'))} | {_fmt(b.get('rmse'))} | "
                     f"{_fmt(a.get('rmse'))} | {_fmt(b.get('bias'))} | {_fmt(a.get('bias'))} | "
                     f"{_fmt(b.get('chi2_per_dof'))} | {_fmt(a.get('chi2_per_dof'))} |")
    for mc in r.get("mohr_coulomb_tests") or ([r["mohr_coulomb"]] if r.get("mohr_coulomb") else []):
        m = mc["measured"]
        title = "triaxial tests" if mc.get("test") == "triaxial" else "direct shear tests"
        lines += ["", f"## Mohr–Coulomb (lab data: {title})", "",
                  "| | c [kPa] | φ [deg] | c error [%] | φ error [deg] |", "|---|---|---|---|---|",
                  f"| measured | {_fmt(_scaled(m['cohesion [Pa]'], 1e-3), 4)} | "
                  f"{_fmt(m['friction_angle [deg]'], 4)} | | |"]
        for name in ("before", "after"):
            e = mc[name]
            lines.append(f"| model {name} | {_fmt(_scaled(e['cohesion [Pa]'], 1e-3), 4)} | "
                         f"{_fmt(e['friction_angle [deg]'], 4)} | {_fmt(_scaled(e['cohesion_error [-]'], 100))} | "
                         f"{_fmt(e['friction_angle_error [deg]'])} |")
        lines.append("")
        for name in ("measured", "before", "after"):
            if mc[name].get("error"):
                lines += [f"No Mohr–Coulomb fit of the {name} values: {mc[name]['error']}", ""]
        if mc.get("test") == "triaxial":
            lines.append(f"(c and φ of the envelopes of the peak Mohr circles, σ1 = N σ3 + 2c√N fitted to the "
                         f"measured and the model's {mc['strength']} at the same confining pressures.)")
        else:
            lines.append("(c and φ of straight lines fitted to the measured shear strengths and to the model's "
                         "predictions at the same normal stresses.)")
    if r["heldout"]:
        lines += ["", f"Held-out rows {r['heldout']['rows']}: MAPE before/after " + ", ".join(
            f"{q} {_fmt(r['heldout']['before'].get(q, {}).get('mape_pct'))}/"
            f"{_fmt(r['heldout']['after'].get(q, {}).get('mape_pct'))} %" for q in d["quantities"])]
    cv = r["cross_validated"]
    lines += ["", f"Leave-one-condition-out error (whitened RMS, 1 = noise): {_fmt(cv['null_model_rmse'])} "
              f"without, {_fmt(cv['final_model_rmse'])} with the final model.", ""]
    lines += ["## Candidates", "", "| effect | stage | value | ΔBIC | explained | LOO RMS | accepted |",
              "|---|---|---|---|---|---|---|"]
    for c in r["ranking"]:
        acc = "" if c["stage"] != "fitted" else ("yes" if c.get("accepted") else "no: " + "; ".join(
            c.get("rejected_because", [])))
        lines.append(f"| {c['effect']} | {c['stage']} | {_fmt(c['value'], 4)} {c['unit']} | {_fmt(c['delta_bic'])} | "
                     f"{_fmt(c.get('explained_fraction'))} | {_fmt(c.get('cross_validated_rmse'))} | {acc} |")
    if r["indistinguishable"]:
        lines += ["", "## Indistinguishable", ""]
        for i in r["indistinguishable"]:
            lines.append(f"- **{' and '.join(i['effects'])}**: fitted predictions {i['prediction_separation']:.1f} "
                         f"standard uncertainties apart over this design, ΔBIC {i['delta_bic']:.1f}"
                         + (f"; both fit within the noise, their patterns at cosine {i['pattern_cosine']:.2f}"
                            if i.get("both_fit_the_noise") else "") + ". To separate them: "
                         + "; ".join(x for x in [i.get("separating_measurement")] + i["separating_test"] if x) + ".")
    if r.get("combinations"):
        lines += ["", "## Two effects that fit as well", "",
                  "The added effect nearer the scene's own value with another candidate on top fits the data as "
                  "well (found by interpolating the library's runs; then run, and where its run set missed, the "
                  "other effect fitted with real runs, at the added effect's value and again half way nearer the "
                  "scene's): the data cannot tell the one from the two, and the added effect's value holds only if "
                  "it acts alone. \"In the pair\": the value nearest the scene's own whose pair still fits (ΔBIC of "
                  "the pair against the one below the BIC margin, real runs; marked \"or nearer\" where a pair still "
                  "fitted at the search's last value); every pair run is listed below the table.", "",
                  "| added effect (alone) | in the pair | other effect | χ² alone → pair (real runs) "
                  "| ΔBIC of the pair | to tell |",
                  "|---|---|---|---|---|---|"]
        for c in r["combinations"]:
            a, b = c["effects"]
            ua, ub = ("" if u == "-" else f" {u}" for u in c["units"])
            further = " (or nearer)" if c.get("stopped") in ("levels", "floor") else ""
            lines.append(f"| {a} {_fmt(c['single_value'], 4)}{ua} | {_fmt(c['values'][a], 4)}{ua}{further} | {b} "
                         f"{_fmt(c['values'][b], 4)}{ub} | {_fmt(c['single_chi2'])} → "
                         f"{_fmt(c['chi2'])} | {_fmt(c['delta_bic_real'])} | {c['separates_by']} |")
        for c in r["combinations"]:
            a, b = c["effects"]
            lines.append("")
            lines.append(f"Pairs of {a} and {b} run: " + "; ".join(
                f"{_fmt(t['values'][a], 4)} with {_fmt(t['values'][b], 4)} ({t['how']}) χ² {_fmt(t['chi2'])}, "
                f"ΔBIC {_fmt(t['delta_bic_real'])}"
                + (f", held-out χ² {_fmt(t['heldout_chi2'])}" if t.get("heldout_chi2") is not None else "")
                + ("" if t['fits'] else ", does not fit as well")
                for t in c.get("tried") or []) + ".")
            if c.get("heldout_chi2") is not None:
                lines.append(f"On the {c['heldout_points']} held-out point{'' if c['heldout_points'] == 1 else 's'} "
                             "(kept out of every fit): χ² "
                             f"{_fmt(c['single_heldout_chi2'])} with {a} alone, {_fmt(c['heldout_chi2'])} with the "
                             "pair in the table.")
    ranges = r.get("consistent_ranges") or []
    if ranges:
        lines += ["", "## What the data leave open", "",
                  "Values of each candidate that fit these data as well as the model as given (deviance within "
                  "4 of it, the free parameters refitted; over the simulated values only). Open: the range holds "
                  "a level of the library, so the data neither demand nor exclude that effect.", "",
                  "| effect | scene's value | consistent values | edges (lower / upper) | open | to tell |",
                  "|---|---|---|---|---|---|"]
        for c in ranges:
            unit = "" if c["unit"] == "-" else f" {c['unit']}"
            lines.append(f"| {c['effect']} | {_fmt(c['scene_value'], 4)}{unit} | {_fmt(c['consistent'][0], 4)} – "
                         f"{_fmt(c['consistent'][1], 4)} | {c['lower_edge']} / {c['upper_edge']} | "
                         f"{'yes' if c['open'] else 'no'} | {c['separates_by'] if c['open'] else ''} |")
    if r["residual_structure"]:
        lines += ["", "## What the residual follows", ""]
        for s in r["residual_structure"]:
            lines.append(f"- {s['quantity']}: {s['follows']} (R² {s['r2']:.2f}, mean whitened residual "
                         f"{s['mean_residual']:.2f})")
    lines += ["", "## Noise", ""]
    for q, n in r["noise"].items():
        lines.append(f"- {q}: simulation sd {_fmt(n['simulation_sd'])} between {n['replicates']} replicates "
                     f"(of a mean {_fmt(n['simulation_sd_of_mean'])}); measured sd "
                     f"{_fmt(n['measured_sd_mean'])}"
                     + (f"; the beds' offsets common to every condition {_fmt(100 * n['bed_offset_sd_relative'])} % sd"
                        if n.get("bed_offset_sd_relative") is not None else "")
                     + (f" ({_fmt(100 * n['common_offset_sd_relative'])} % with the independent errors' share taken "
                        f"out; the mean's common offset {_fmt(100 * n['common_offset_sd_of_mean_relative'])} %, "
                        + ("in chi2 and the intervals)" if n.get("common_offset_in_likelihood") else
                           "not in chi2 or the intervals: --common-offset)")
                        if n.get("common_offset_sd_of_mean_relative") is not None else ""))
    if r["notes"]:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in r["notes"]]
    if pngs:
        lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in pngs]
    lines += ["", "Runnable calibrated scene: `warpdem run calibrated.usda`."]
    material = r.get("calibrated_material")
    if material:
        lines += ["", f"The calibrated soil for other scenes: `{material['file']}`. Reference it from a scene's own "
                      f"material prim, with no values of its own: `def Material \"{material['material']}\" (prepend "
                      f"references = @{material['file']}@) {{}}`; that scene must choose the same contact-law parts "
                      f"({material['contact_parts'].replace(';', ', ')}), or it is refused."]
        if material.get("profile"):
            lines += ["", f"Also: {material['profile']}."]
    lines += [""]
    return "\n".join(lines)


def _save(fig, path: Path) -> Path:
    """Lay out ``fig``, write it to ``path`` (PNG, 110 dpi) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plots(result, data, folder: Path) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.tables
    Q = data.quantities
    out = []
    fig, axes = plt.subplots(1, len(Q), figsize=(4.2 * len(Q), 4), squeeze=False)
    for j, q in enumerate(Q):
        ax = axes[0, j]
        m = t["measured"][:, j]
        ok = np.isfinite(m)
        ax.errorbar(m[ok], t["before"][ok, j], xerr=t["u_before"][ok, j], fmt="o", mfc="none", label="before",
                    alpha=0.8)
        ax.errorbar(m[ok], t["after"][ok, j], xerr=t["u"][ok, j], fmt="s", label="after", alpha=0.8)
        lo = np.nanmin([m[ok].min(), t["before"][ok, j].min(), t["after"][ok, j].min()])
        hi = np.nanmax([m[ok].max(), t["before"][ok, j].max(), t["after"][ok, j].max()])
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel(f"measured {q} [{data.units()[q]}]")
        ax.set_ylabel(f"simulated {q} [{data.units()[q]}]")
        ax.legend(fontsize=8)
    fig.suptitle(f"verdict: {result.verdict}" + (f" ({', '.join(result.effects_added)})" if result.effects_added else ""))
    out.append(_save(fig, folder / "measured_vs_simulated.png"))

    # a factor every row gives as a number, or (a file of direct shear and triaxial rows) the rows that give it
    numeric = [f for f in data.factors if all(isinstance(c.get(f), (int, float)) or (is_lab_path(f) and f not in c)
                                              for c in data.conditions)]
    if numeric:
        fig, axes = plt.subplots(len(Q), len(numeric), figsize=(3.6 * len(numeric), 3 * len(Q)), squeeze=False)
        for j, q in enumerate(Q):
            for k, f in enumerate(numeric):
                ax = axes[j, k]
                x = np.array([c.get(f, math.nan) for c in data.conditions], float)
                for key, style in (("before", "o"), ("after", "s")):
                    r = (t["measured"][:, j] - t[key][:, j]) / t["u_before" if key == "before" else "u"][:, j]
                    ax.plot(x, r, style, mfc="none" if key == "before" else None, label=key)
                ax.axhline(0, color="k", lw=0.8)
                ax.axhspan(-2, 2, color="0.9", zorder=0)
                ax.set_xlabel(f)
                ax.set_ylabel(f"{q}: (meas − sim)/u")
                if j == 0 and k == 0:
                    ax.legend(fontsize=8)
        out.append(_save(fig, folder / "residual_vs_factors.png"))

    # shear: tau(sigma), lines c + sigma tan(phi); triaxial: sigma_1(sigma_3), lines N sigma_3 + 2c sqrt(N)
    for k, mc in enumerate(result.mohr_coulomb_tests or ([result.mohr_coulomb] if result.mohr_coulomb else [])):
        triaxial = mc.get("test", "shear") == "triaxial"
        strength = mc.get("strength", "shear_strength")
        j = Q.index(strength)
        stress = np.array([c.get(mc.get("stress", "lab.normal_stress"), math.nan) for c in data.conditions], float)
        offset = stress if strength == "peak_deviator_stress" else 0.0
        grid = np.linspace(0.0, 1.1 * np.nanmax(stress), 50)
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for key, style, label in (("measured", "ko", "measured"), ("before", "C0o", "model before"),
                                  ("after", "C1s", "model after")):
            y = (t["measured"][:, j] if key == "measured" else t[key][:, j]) + offset
            c, phi = mc[key]["cohesion [Pa]"], math.radians(mc[key]["friction_angle [deg]"])
            ax.plot(1e-3 * stress, 1e-3 * y, style, mfc="none" if key == "before" else None,
                    label=f"{label}: c {1e-3 * c:.3g} kPa, φ {mc[key]['friction_angle [deg]']:.3g}°")
            if not math.isfinite(phi):
                continue
            if triaxial:
                n = (1.0 + math.sin(phi)) / (1.0 - math.sin(phi))
                line = n * grid + 2.0 * c * math.sqrt(n)
            else:
                line = c + grid * math.tan(phi)
            ax.plot(1e-3 * grid, 1e-3 * line, style[:2] + ("--" if key != "after" else "-"), lw=0.8)
        ax.set_xlabel("confining pressure σ3 [kPa]" if triaxial else "normal stress [kPa]")
        ax.set_ylabel("peak axial stress σ1 [kPa]" if triaxial else "shear strength [kPa]")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
        out.append(_save(fig, folder / ("mohr_coulomb.png" if k == 0 else f"mohr_coulomb_{mc['test']}.png")))

    interpolated = [c for c in result.ranking if c["stage"] == "interpolated"]
    if interpolated:
        fig, ax = plt.subplots(figsize=(6, 0.45 * len(interpolated) + 1.2))
        names = [c["effect"] for c in interpolated][::-1]
        values = [c["delta_bic"] for c in interpolated][::-1]
        ax.barh(names, values, color=["tab:green" if v < -result.design["bic_margin"] else "tab:gray" for v in values])
        ax.axvline(-result.design["bic_margin"], color="k", ls="--", lw=0.8)
        ax.set_xlabel("ΔBIC against the null model (interpolated; lower explains more)")
        out.append(_save(fig, folder / "candidates.png"))
    return out
