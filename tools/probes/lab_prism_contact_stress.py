"""Probe (issue 14): the contact stress of the triaxial prism split into its parts, through the axial
loading: the Hertz repulsion and the SJKR attraction (sjkr_reduce_off, k [J/m^3]), sigma = (1/V) sum F d n n over
sphere-sphere contacts (compression positive), V the prism's current volume. Tests whether the cohesive sample's gain
is an effective-stress one: Delta q = (N - 1) |p_coh| with p_coh the attraction's mean stress at peak.

    PYTHONPATH=. python tools/probes/lab_prism_contact_stress.py K PRESSURES [CHUNKS]
    PYTHONPATH=. python tools/probes/lab_prism_contact_stress.py 2e6 18e3,54e3,91e3 25
    EXTRA=contact.rolling=epsd2,soil.rolling_friction=0.3 TAG=_r03 PYTHONPATH=. python ...   # more settings

scenes/lab_shear_ci.usda with Hertz (E 1e8 Pa, nu 0.3: the scene's soil), the default TriaxialPrism, lattice seed 1,
on the CPU (E_STAR the scene soil's, fixed here: EXTRA must not change E or nu); prints one JSON line a test and
writes /tmp/prism_stress_k{K}{TAG}.json (tools/BENCHMARKS.md 2026-12-25, docs/lab.md "Stress by stress"). Normal
forces only (tangential ones left out)."""
import json, os, sys, time
import numpy as np

from warpdem.scene.usd_read import load_scene
from warpdem.sweep.plan import scene_for
from warpdem.lab.triaxial import TriaxialPrism, build_worlds, _prepared, _phase_rows, _result, LATERAL_FACES
from warpdem.lab.sample import preparation_scene

E, NU = 1e8, 0.3
E_STAR = E / (2 * (1 - NU ** 2))


def contact_stress(pos, rad, k, volume):
    """(3,3) repulsive and cohesive stress tensors [Pa] (compression positive), contacts, mean overlap/r."""
    n = len(pos)
    rep, coh = np.zeros((3, 3)), np.zeros((3, 3))
    contacts, rel = 0, []
    for i0 in range(0, n, 256):
        i = np.arange(i0, min(n, i0 + 256))
        d = pos[None, :, :] - pos[i, None, :]
        dist = np.linalg.norm(d, axis=2)
        delta = rad[i, None] + rad[None, :] - dist
        mask = (delta > 0) & (np.arange(n)[None, :] > i[:, None])
        ii, jj = np.nonzero(mask)
        if not len(ii):
            continue
        r1, r2, dl, dd = rad[i[ii]], rad[jj], delta[ii, jj], dist[ii, jj]
        nvec = d[ii, jj] / dd[:, None]
        rstar = r1 * r2 / (r1 + r2)
        f_rep = 4.0 / 3.0 * E_STAR * np.sqrt(rstar) * dl ** 1.5
        area = np.pi / 4.0 * dl * (2 * (r1 + r2) - dl) * (2 * r1 - dl) * (2 * r2 - dl) / dd ** 2
        f_coh = k * area
        outer = nvec[:, :, None] * nvec[:, None, :] * dd[:, None, None]
        rep += np.einsum("c,cab->ab", f_rep, outer)
        coh -= np.einsum("c,cab->ab", f_coh, outer)
        contacts += len(ii)
        rel.append(dl / np.minimum(r1, r2))
    rel = np.concatenate(rel) if rel else np.zeros(1)
    return rep / volume, coh / volume, contacts, float(rel.mean())


def sliding_share(sim, start: int, count: int, mu: float, nu: float = NU) -> tuple:
    """(share of the world's sphere-sphere contacts whose stored tangential spring force is at the Coulomb cap, 98 %
    of mu times the Hertz repulsion or more; contacts) from the neighbour lists' history (Mindlin S_t = 8 G* sqrt(R*
    delta), G* = E / (4 (2 - nu)(1 + nu)) for one material; the cap's damping part left out)."""
    lane = next(ln for f, ln in sim.part_set.history if f.name == "tangential_displacement")
    g_star = E / (4.0 * (2.0 - nu) * (1.0 + nu))
    st = sim.state
    idx, cnt = st.neighbor_index.numpy(), st.neighbor_count.numpy()
    hist = st.contact_history.numpy()
    pos = st.particle_position.numpy().astype(np.float64)
    rad = sim.model.particle_radius.numpy().astype(np.float64)
    slots = np.arange(idx.shape[0])[:, None]
    owners = np.arange(start, start + count)
    valid = slots < cnt[None, owners]
    s_idx, o_idx = np.nonzero(valid)
    i = owners[o_idx]
    j = idx[s_idx, i]
    keep = (j > i) & (j < start + count)
    s_idx, i, j = s_idx[keep], i[keep], j[keep]
    d = np.linalg.norm(pos[j] - pos[i], axis=1)
    delta = rad[i] + rad[j] - d
    touching = delta > 0
    s_idx, i, j, delta = s_idx[touching], i[touching], j[touching], delta[touching]
    rstar = rad[i] * rad[j] / (rad[i] + rad[j])
    f_rep = 4.0 / 3.0 * E_STAR * np.sqrt(rstar) * delta ** 1.5
    xi = hist[s_idx, i, lane:lane + 3].astype(np.float64)
    f_spring = 8.0 * g_star * np.sqrt(rstar * delta) * np.linalg.norm(xi, axis=1)
    return float(np.mean(f_spring >= 0.98 * mu * f_rep)) if len(delta) else 0.0, int(len(delta))


def probe_scene(k: float):
    """scenes/lab_shear_ci.usda with Hertz, SJKR (``sjkr_reduce_off``) of k [J/m^3] where k > 0, and the settings of
    the EXTRA environment variable (PATH=VALUE,...)."""
    scene = load_scene("scenes/lab_shear_ci.usda")
    settings = {"contact.normal": "hertz"}
    if k > 0:
        settings.update({"contact.cohesion": "sjkr_reduce_off", "soil.cohesion_energy_density": k})
    for item in filter(None, os.environ.get("EXTRA", "").split(",")):
        path, _, value = item.partition("=")
        try:
            settings[path] = float(value)
        except ValueError:
            settings[path] = value
    scene = scene_for(scene, settings)
    return scene


def main():
    k = float(sys.argv[1])
    pressures = [float(v) for v in sys.argv[2].split(",")]
    chunks = int(sys.argv[3]) if len(sys.argv) > 3 else 20
    scene = probe_scene(k)
    prism = TriaxialPrism()
    tests = [(p, 1) for p in pressures]
    prep_scene = scene if prism.prep_friction is None else preparation_scene(scene, prism)
    t0 = time.time()
    first, worlds1, plan = build_worlds(prep_scene, tests, prism, device="cpu")
    first.step(plan["settle_steps"])
    samples = _prepared(first, worlds1)
    integrals = [{name: w1["tools"][name]._drive(first, "integral").numpy().copy() for name in LATERAL_FACES}
                 for w1 in worlds1]
    settled = first.state.step_count
    blocks = [[_phase_rows(first, w1, 0, False)] for w1 in worlds1]
    sim, worlds, plan = build_worlds(scene, tests, prism, device="cpu", samples=samples)
    for kk, w2 in enumerate(worlds):
        for name in LATERAL_FACES:
            w2["tools"][name]._drive(sim, "integral").assign(integrals[kk][name])
    total = plan["shear_steps"]
    per = max(1, total // chunks)
    snaps = []  # (time, per world stats)
    done = 0
    rad_all = sim.model.particle_radius.numpy().astype(np.float64)
    while done < total:
        step = min(per, total - done)
        sim.step(step)
        done += step
        pos_all = sim.state.particle_position.numpy().astype(np.float64)
        stats = []
        for (start, count) in sim.model.world_ranges:
            pos, rad = pos_all[start:start + count], rad_all[start:start + count]
            lo, hi = pos.min(axis=0) - rad.max(), pos.max(axis=0) + rad.max()
            stats.append((pos, rad, lo, hi))
        snaps.append((sim.state.step_count, [contact_stress(p, r, k, 1.0) for p, r, _, _ in stats],
                      [sliding_share(sim, a, n, scene.soil.friction) for a, n in sim.model.world_ranges]))
    for kk, w2 in enumerate(worlds):
        blocks[kk].append(_phase_rows(sim, w2, settled, True))
    results = [_result(s3, rows, n, sim.state.step_count, 0.0, w["faces"], sim.dt, False)
               for (s3, _), rows, (_, n), w in zip(tests, blocks, sim.model.world_ranges, worlds)]
    out = []
    for kk, r in enumerate(results):
        times = r.time
        ipk = r.peak_index
        t_peak = times[ipk]
        # the snapshot nearest the peak: snapshot step -> time
        snap_t = [(settled + s) * sim.dt for s, _, _ in snaps]
        j = int(np.argmin([abs(t - t_peak) for t in snap_t]))
        volume = float(r.width_x[ipk] * r.width_y[ipk] * r.height[ipk])
        rep, coh, contacts, rel = snaps[j][1][kk]
        rep, coh = rep / volume, coh / volume
        row = {"sigma3": r.confining_pressure, "peak_q": float(r.peak_deviator_stress),
               "eps_peak": float(r.axial_strain[ipk]), "snap_time_from_peak": float(snap_t[j] - t_peak),
               "contacts": contacts, "coordination": 2 * contacts / r.particles, "mean_overlap_over_r": rel,
               "rep_diag": np.diag(rep).tolist(), "coh_diag": np.diag(coh).tolist(),
               "p_rep": float(np.trace(rep) / 3), "p_coh": float(np.trace(coh) / 3),
               "sigma1_meas": float(r.axial_stress[ipk]), "sigma3_meas": float(r.lateral_stress[ipk].mean()),
               "sliding_share": snaps[j][2][kk][0],
               "history": [{"step": s, "p_coh": float(np.trace(st[kk][1]) / 3 / volume),  # the peak's volume
                            "zz_rep": float(st[kk][0][2, 2] / volume), "zz_coh": float(st[kk][1][2, 2] / volume),
                            "sliding_share": sl[kk][0]}
                           for s, st, sl in snaps]}
        out.append(row)
        print(json.dumps({k_: v for k_, v in row.items() if k_ != "history"}), flush=True)
    print("wall", round(time.time() - t0, 1))
    json.dump(out, open(f"/tmp/prism_stress_k{k:g}{os.environ.get('TAG', '')}.json", "w"), indent=1)


if __name__ == "__main__":
    main()
