"""Probe (issue 14): the contact stress of the 40 mm shear box split into the Hertz repulsion and the SJKR
attraction at the peak (as tools/probes/lab_prism_contact_stress.py), per test.

    PYTHONPATH=. python tools/probes/lab_box_contact_stress.py 2e6 20e3,40e3,60e3,80e3 20

The default ShearBox (BOX=platen_friction=1.0,...: its float fields), lattice seed 1, the CPU; writes
/tmp/box_stress_k{K}{TAG}.json. It shears to 1.3 x the box's displacement without the lab's
extension rule, so a peak may differ from shear_tests' by the rows that rule would add or cut."""
import json, math, os, sys, time
import numpy as np
sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from lab_prism_contact_stress import contact_stress, probe_scene, sliding_share  # noqa: E402
from warpdem.lab.shear_box import ShearBox, build_worlds, prepare_samples, _result
from warpdem.lab.sample import preparation_scene


def main():
    k = float(sys.argv[1])
    stresses = [float(v) for v in sys.argv[2].split(",")]
    chunks = int(sys.argv[3]) if len(sys.argv) > 3 else 20
    scene = probe_scene(k)
    fields = (item.split("=") for item in filter(None, os.environ.get("BOX", "").split(",")))
    box = ShearBox(**{name: float(value) for name, value in fields})
    tests = [(s, 1) for s in stresses]
    t0 = time.time()
    assert box.prep_friction is not None
    prep = preparation_scene(scene, box)
    first, worlds1, samples = prepare_samples(prep, tests, box, "cpu")
    plan = worlds1[0][3]
    every = plan["record_every"]
    settle = int(samples[0]["settle_steps"])
    sim, worlds = build_worlds(scene, tests, box, device="cpu", samples=samples)
    for (_, _, lid2, _), smp in zip(worlds, samples):
        lid2._drive(sim, "integral").assign(smp["lid_integral"])
    total = plan["hold_steps"] + int(math.ceil(1.3 * plan["shear_steps"] / every)) * every
    per = max(every, (total // chunks) // every * every)
    rad_all = sim.model.particle_radius.numpy().astype(np.float64)
    snaps, done = [], 0
    while done < total:
        step = min(per, total - done)
        sim.step(step)
        done += step
        pos_all = sim.state.particle_position.numpy().astype(np.float64)
        snaps.append((sim.state.step_count, [(contact_stress(pos_all[a:a + n], rad_all[a:a + n], k, 1.0),
                                              float(pos_all[a:a + n, 2].max() - pos_all[a:a + n, 2].min()
                                                    + 2 * rad_all[a:a + n].mean()))
                                             for a, n in sim.model.world_ranges],
                      [sliding_share(sim, a, n, scene.soil.friction) for a, n in sim.model.world_ranges]))
    phases = [[(first, lo1, up1, li1, 0, p1["top"]), (sim, lo, up, li, settle, smp["lid"])]
              for (lo1, up1, li1, p1), (lo, up, li, _), smp in zip(worlds1, worlds, samples)]
    results = [_result(sigma, world[3], ph, n) for (sigma, _), world, ph, (_, n)
               in zip(tests, worlds, phases, sim.model.world_ranges)]
    out = []
    for kk, r in enumerate(results):
        sel = np.flatnonzero(r.shearing)
        ipk = sel[np.argmax(r.shear_stress[sel])]
        t_peak = r.time[ipk]
        j = int(np.argmin([abs((settle + s) * sim.dt - t_peak) for s, _, _ in snaps]))
        (rep, coh, contacts, rel), height = snaps[j][1][kk]
        volume = box.side ** 2 * height
        rep, coh = rep / volume, coh / volume
        row = {"sigma_n": r.normal_stress, "peak_tau": float(r.shear_stress[ipk]),
               "peak_displacement": float(r.displacement[ipk]), "contacts": contacts,
               "coordination": 2 * contacts / r.particles, "mean_overlap_over_r": rel,
               "rep_diag": np.diag(rep).tolist(), "coh_diag": np.diag(coh).tolist(), "rep_xz": float(rep[0, 2]),
               "coh_xz": float(coh[0, 2]), "p_rep": float(np.trace(rep) / 3), "p_coh": float(np.trace(coh) / 3),
               "lid_sigma_at_peak": float(r.lid_force[ipk] / r.area), "sliding_share": snaps[j][2][kk][0]}
        out.append(row)
        print(json.dumps(row), flush=True)
    print("wall", round(time.time() - t0, 1))
    json.dump(out, open(f"/tmp/box_stress_k{k:g}{os.environ.get('TAG', '')}.json", "w"), indent=1)


if __name__ == "__main__":
    main()
