"""Issue 10, acceptance 4: the contact law against an independent float64 integration of it.

The reference (:class:`Reference`) is written here in plain numpy from ../shared/PHYSICS.md and
calls nothing of warpdem: Hertz-Mindlin or linear normal force with the damping derived from e,
the tangential spring xi rotated onto the tangent plane every step then xi += v_t dt with
F_t = -S_t xi - gamma_t v_t and the Coulomb cap, rolling resistance type A (one common arm R*)
or EPSD, and the time integration of the engine (symplectic Euler: v += F/m dt, then
x += v dt; the contact point at r - delta/2 from each centre of a pair, at r - delta for a
wall). It steps K independent two-body systems at once, in float64, from the float32 initial
values the engine starts from; the engine steps the same systems in float32. Where PHYSICS.md
leaves a choice open, the reference takes the one the engine documents: the linear dashpot
gamma = -2 beta sqrt(K m*) (rebound ratio exactly e), the Coulomb and rolling caps on |F_n| with
its damping part, EPSD's k_n the Hertz secant F_n / delta (as LIGGGHTS), and type A never more
than I_c w / dt (I_c the centroidal moments of the two bodies in series: the inertia the torque turns).

What float32 costs: the engine's positions, velocities and forces are float32, so its results
differ from the reference by rounding, 1e-6 to 3e-6 of the impact speed after one collision
(measured, in each test's docstring); the tolerances sit well above that and well below the
effect of the mutations that the tests are meant to catch. Each contact starts between two
steps, never within rounding of a step boundary (there float32 and float64 could start it a
step apart).

Mutation runs on the CPU (each applied to the contact law, then in warpdem/kernels/contact_laws.py, now the parts in
warpdem/contact/parts/; the tests run, reverted):

- xi not rotated onto the tangent plane (new_xi = xi + v_t dt): rolling_off fails (overlap 2.8e-7 m
  from the reference against 1e-8, velocity 1.1e-3 m/s against 3.8e-5, force balance 22 % against 1 %),
  spinning_spheres fails (2.3e-4 m/s against 1e-5), rolling_torques with friction fails (8e-5, 9e-3).
- gamma_t from S_n instead of S_t: on_a_wall fails (hertz 1.0e-2 m/s, linear 3.9e-2 against 1e-5),
  spinning_spheres fails (4.3e-3), rolling_torques with friction fails (8e-3, 2.8e-2).
- the rolling torque on b dropped (type A and EPSD): rolling_torques fails for all four part sets
  (r dw 0.06-0.18 m/s against 2e-5), the analytic test fails (I_b dw_b = 0), and so do the eight
  rolling sets of test_angular_momentum.
- the rolling torque on b with the wrong sign: the same tests fail (0.12-0.35 m/s; I_b dw_b = -1x).
- type A through each sphere's own arm r - delta/2 (the code before the fix): rolling_torques fails
  for constant_torque (0.27-0.35 m/s), the analytic test fails (I dw 1.56x on a, 2.73x on b), and
  test_angular_momentum's four constant_torque sets fail; EPSD is unchanged.
- epsd2 with its stored torque rotated onto the tangent plane (as epsd does; LIGGGHTS' epsd2 keeps it in
  the world frame): rolling_torques fails for epsd2 with and without friction (r dw 3.3e-4 m/s against 2e-5).
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from warpdem import ContactLaw, Material, ModelBuilder, Simulation

from helpers import DEVICE

DENSITY, YOUNG, POISSON = 2600.0, 5e7, 0.3


# --- the reference: plain numpy, float64 -------------------------------------------------------

def _dot(a, b):
    return np.einsum("ki,ki->k", a, b)


def _onto_plane(v, n):
    """v rotated onto the plane normal to n, its length kept (PHYSICS.md: "rotated onto the
    current tangent plane")."""
    length = np.linalg.norm(v, axis=1)
    vt = v - _dot(v, n)[:, None] * n
    lt = np.linalg.norm(vt, axis=1)
    scale = np.where(lt > 1e-30, length / np.where(lt > 1e-30, lt, 1.0), 0.0)
    return vt * scale[:, None]


@dataclass
class Law:
    """One material pair and the parts of the law (PHYSICS.md), in SI units."""

    normal: str = "hertz"
    tangential: str = "history"
    rolling: str = "none"
    youngs: float = YOUNG  # E of both bodies [Pa]
    poisson: float = POISSON  # nu of both bodies [-]
    restitution: float = 0.5
    friction: float = 0.3
    rolling_friction: float = 0.0
    stiffness_n: float = 0.0  # linear: k_n of each body [N/m] (in series: K_n = k_n / 2)
    stiffness_t: float = 0.0  # linear: k_s of each body [N/m]
    eta_r: float = 0.3  # EPSD rolling damping ratio [-]

    def __post_init__(self):
        # contact-steps counted by regime, to show which branches of the rolling parts a test ran
        self.steps_spin_capped = self.steps_at_limit = self.steps_elastic = 0
        self.steps_slipping = self.steps_sticking = 0
        e, nu = self.youngs, self.poisson
        self.e_star = 1.0 / (2 * (1 - nu * nu) / e)
        self.g_star = 1.0 / (2 * 2 * (2 - nu) * (1 + nu) / e)
        ln_e = math.log(self.restitution)
        self.beta = ln_e / math.sqrt(ln_e * ln_e + math.pi * math.pi) if self.restitution < 1 else 0.0

    def contact(self, n, overlap, v_rel, w_rel, r_eff, m_eff, i_roll, xi, roll, dt, i_spin=None):
        """Force on a, rolling torque on a, the new xi and EPSD spring; (K, 3) arrays, K contacts."""
        if self.normal == "hertz":
            root = np.sqrt(r_eff * overlap)
            elastic = 4.0 / 3.0 * self.e_star * root * overlap
            s_n = 2.0 * self.e_star * root
            s_t = 8.0 * self.g_star * root
            damping = -2.0 * math.sqrt(5.0 / 6.0) * self.beta
            secant = elastic / overlap
        else:
            s_n = np.full_like(overlap, self.stiffness_n / 2)
            s_t = np.full_like(overlap, self.stiffness_t / 2)
            elastic = s_n * overlap
            damping = -2.0 * self.beta  # linear spring-dashpot: rebound ratio exactly e
            secant = s_n
        v_n = _dot(v_rel, n)
        f_n = elastic - damping * np.sqrt(s_n * m_eff) * v_n
        force = f_n[:, None] * n
        # the normal force that caps friction (and rolling): |F_n|, or max(F_n, 0) for the _compressive parts
        load = np.maximum(f_n, 0.0) if self.tangential.endswith("_compressive") else np.abs(f_n)
        new_xi = np.zeros_like(xi)
        if self.tangential.startswith("history"):
            v_t = v_rel - v_n[:, None] * n
            new_xi = _onto_plane(xi, n) + v_t * dt
            dashpot = (damping * np.sqrt(s_t * m_eff))[:, None] * v_t
            stick_only = self.tangential.startswith("history_stick")
            # always (history): the cap binds on spring + dashpot; while sticking only (LIGGGHTS
            # tangential history): the spring alone is compared with the cap, the dashpot added below it
            f_t = -s_t[:, None] * new_xi - (0.0 if stick_only else dashpot)
            limit = self.friction * load
            size = np.linalg.norm(f_t, axis=1)
            slips = size > limit
            self.steps_slipping += int(slips.sum())
            self.steps_sticking += int((~slips).sum())
            f_t[slips] *= (limit[slips] / size[slips])[:, None]
            new_xi[slips] = -f_t[slips] / s_t[slips, None]
            if stick_only:
                f_t[~slips] -= dashpot[~slips]
            force = force + f_t
        torque = np.zeros_like(xi)
        new_roll = np.zeros_like(xi)
        w_roll = w_rel - _dot(w_rel, n)[:, None] * n
        mu_r = self.rolling_friction
        if self.rolling == "constant_torque":
            # tau_r = -mu_r |F_n| R* w_hat on a, + on b; never more than I_c w / dt (I_c: the centroidal
            # moments in series, the inertia the torque turns in a step)
            w = np.linalg.norm(w_roll, axis=1)
            moving = w > 0
            size = np.minimum(mu_r * load * r_eff, i_spin * w / dt)
            self.steps_spin_capped += int((size < mu_r * load * r_eff).sum())
            torque[moving] = -(size[moving] / w[moving])[:, None] * w_roll[moving]
        elif self.rolling == "constant_torque_liggghts":
            # LIGGGHTS rolling_model_cdt.h: mu_r k_n delta R* along the whole relative spin w_rel / |w_rel|, its
            # component along n removed after; k_n delta the elastic normal force; no cap
            w = np.linalg.norm(w_rel, axis=1)
            moving = w > 0
            arm = np.broadcast_to(r_eff, w.shape)
            torque[moving] = -(mu_r * elastic[moving] * arm[moving] / w[moving])[:, None] * w_roll[moving]
        elif self.rolling == "epsd":
            k_r = 2.25 * secant * mu_r**2 * r_eff**2
            spring = _onto_plane(roll, n) - k_r[:, None] * w_roll * dt
            limit = mu_r * r_eff * load
            size = np.linalg.norm(spring, axis=1)
            at_limit = size > limit
            self.steps_at_limit += int(at_limit.sum())
            self.steps_elastic += int((~at_limit).sum())
            spring[at_limit] *= (limit[at_limit] / size[at_limit])[:, None]
            new_roll = spring
            dashpot = (self.eta_r * 2.0 * np.sqrt(i_roll * k_r))[:, None] * w_roll
            torque = spring - np.where(at_limit[:, None], 0.0, dashpot)
        elif self.rolling == "epsd2":
            # LIGGGHTS rolling_model_epsd2.h: k_r = k_t R*^2 (k_t = S_t), the stored torque in the world
            # frame (not rotated), cap mu_r R* |F_n|, no dashpot
            k_r = s_t * r_eff**2
            spring = roll - k_r[:, None] * w_roll * dt
            limit = mu_r * r_eff * load
            size = np.linalg.norm(spring, axis=1)
            at_limit = size > limit
            self.steps_at_limit += int(at_limit.sum())
            self.steps_elastic += int((~at_limit).sum())
            spring[at_limit] *= (limit[at_limit] / size[at_limit])[:, None]
            new_roll = spring
            torque = spring
        return force, torque, new_xi, new_roll


def _float32(x):
    """The value the engine starts from (its state is float32), as float64."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


@dataclass
class Bodies:
    """K spheres (one per system): centres [m], velocities [m/s], spins [rad/s], radius [m], density."""

    position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    radius: float
    density: float = DENSITY
    fixed: bool = False

    def __post_init__(self):
        k = len(self.position)
        self.position = _float32(self.position).reshape(k, 3)
        self.velocity = _float32(np.broadcast_to(self.velocity, (k, 3)))
        self.angular_velocity = _float32(np.broadcast_to(self.angular_velocity, (k, 3)))
        self.mass = 4.0 / 3.0 * math.pi * self.radius**3 * self.density
        self.inertia = 0.4 * self.mass * self.radius**2


class Reference:
    """K independent two-body systems, sphere a against b (spheres, or the wall z = 0 if b is None),
    stepped in float64 as the engine steps them."""

    def __init__(self, law: Law, dt: float, a: Bodies, b: Bodies | None, gravity=(0.0, 0.0, 0.0)):
        self.law, self.dt, self.b = law, dt, b
        self.g = np.asarray(gravity, dtype=np.float64)
        self.r = [a.radius, b.radius if b else 0.0]
        self.m = [a.mass, b.mass if b else math.inf]
        self.i = [a.inertia, b.inertia if b else math.inf]
        bodies = [a, b] if b else [a]
        self.x = [p.position.copy() for p in bodies]
        self.v = [p.velocity.copy() for p in bodies]
        self.w = [p.angular_velocity.copy() for p in bodies]
        k = len(a.position)
        self.xi = np.zeros((k, 3))
        self.roll = np.zeros((k, 3))

    def step(self):
        law, dt = self.law, self.dt
        ra, rb = self.r
        xa, va, wa = self.x[0], self.v[0], self.w[0]
        if self.b is None:  # the plane z = 0, normal +z: R* = r, m* = m, contact point r - delta below a
            n = np.broadcast_to([0.0, 0.0, 1.0], xa.shape)
            overlap = ra - xa[:, 2]
            arm_a, arm_b = ra - overlap, 0.0 * overlap
            v_rel = va + np.cross(wa, -arm_a[:, None] * n)
            w_rel = wa
            r_eff, m_eff = ra, self.m[0]
            i_roll = self.i[0] + self.m[0] * ra * ra
            i_spin = self.i[0]
        else:
            xb, vb, wb = self.x[1], self.v[1], self.w[1]
            d = xa - xb
            dist = np.linalg.norm(d, axis=1)
            n = d / dist[:, None]
            overlap = ra + rb - dist
            arm_a, arm_b = ra - 0.5 * overlap, rb - 0.5 * overlap
            v_rel = (va + np.cross(wa, -arm_a[:, None] * n)) - (vb + np.cross(wb, arm_b[:, None] * n))
            w_rel = wa - wb
            r_eff, m_eff = ra * rb / (ra + rb), self.m[0] * self.m[1] / (self.m[0] + self.m[1])
            ia, ib = self.i[0] + self.m[0] * ra * ra, self.i[1] + self.m[1] * rb * rb
            i_roll = ia * ib / (ia + ib)
            i_spin = self.i[0] * self.i[1] / (self.i[0] + self.i[1])
        touch = overlap > 0
        force, torque_a, torque_b = (np.zeros_like(xa) for _ in range(3))
        if touch.any():
            t = touch
            ones = np.ones(t.sum())
            f, roll_torque, xi, roll = law.contact(
                n[t], overlap[t], v_rel[t], w_rel[t], r_eff * ones, m_eff * ones, i_roll * ones,
                self.xi[t], self.roll[t], dt, i_spin * ones)
            force[t] = f
            torque_a[t] = np.cross(-arm_a[t, None] * n[t], f) + roll_torque
            torque_b[t] = np.cross(arm_b[t, None] * n[t], -f) - roll_torque
            self.xi[t], self.roll[t] = xi, roll
        self.xi[~touch] = 0.0
        self.roll[~touch] = 0.0
        loads = [(force, torque_a), (-force, torque_b)]
        for body in range(len(self.x)):
            free = body == 0 or not self.b.fixed
            if free:
                f, tq = loads[body]
                self.v[body] = self.v[body] + (f / self.m[body] + self.g) * dt
                self.w[body] = self.w[body] + tq * (dt / self.i[body])
            self.x[body] = self.x[body] + self.v[body] * dt
        return touch

    def run(self, steps: int, every: int):
        """Step ``steps`` times; returns (position, velocity, angular_velocity) samples, each
        (steps // every, bodies, K, 3), and whether each system touched at each sample."""
        out = {"x": [], "v": [], "w": [], "touch": []}
        for k in range(steps):
            touch = self.step()
            if (k + 1) % every == 0:
                out["x"].append(np.array(self.x))
                out["v"].append(np.array(self.v))
                out["w"].append(np.array(self.w))
                out["touch"].append(touch)
        return {key: np.array(v) for key, v in out.items()}


# --- the engine, through the public API only ---------------------------------------------------

# [m] between systems along y. Each system starts in an xz plane (a and b at the same y), so the
# float32 rounding of y (up to 1e-8 m at 0.25 m) enters an overlap only through the y-offset that
# friction builds between a and b during one contact.
SPACING = 0.05


def engine(law: Law, dt: float, a: Bodies, b: Bodies | None, gravity=(0.0, 0.0, 0.0)) -> Simulation:
    """The same K systems in one Simulation, system k shifted by k SPACING along y."""
    def make(name, density):
        extra = {}
        if law.normal == "linear":
            extra = dict(normal_stiffness=law.stiffness_n, shear_stiffness=law.stiffness_t)
        return Material(name, density=density, youngs_modulus=law.youngs, poisson_ratio=law.poisson,
                        friction=law.friction, rolling_friction=law.rolling_friction,
                        restitution=law.restitution, **extra)

    builder = ModelBuilder(gravity=gravity)
    ma = builder.add_material(make("a", a.density))
    mb = builder.add_material(make("b", b.density)) if b else ma
    k = len(a.position)
    shift = np.zeros((k, 3))
    shift[:, 1] = SPACING * np.arange(k)
    builder.add_particles(a.position + shift, a.radius, ma, velocities=a.velocity,
                          angular_velocities=a.angular_velocity)
    if b:
        builder.add_particles(b.position + shift, b.radius, mb, velocities=b.velocity,
                              angular_velocities=b.angular_velocity, fixed=np.full(k, b.fixed))
    else:
        builder.add_wall((0, 0, 0), (0, 0, 1), ma)
    contact = ContactLaw(normal=law.normal, tangential=law.tangential, rolling=law.rolling,
                         rolling_damping_ratio=law.eta_r)
    return Simulation(builder.finalize(DEVICE), dt=dt, contact=contact)


def engine_run(sim: Simulation, steps: int, every: int, bodies: int, k: int):
    """Samples as :meth:`Reference.run` (positions shifted back); ``bodies`` 1 or 2, ``k`` systems."""
    out = {"x": [], "v": [], "w": []}
    shift = np.zeros((k, 3))
    shift[:, 1] = SPACING * np.arange(k)
    for _ in range(steps // every):
        sim.step(every)
        out["x"].append(sim.positions().astype(np.float64).reshape(bodies, k, 3) - shift)
        out["v"].append(sim.velocities().astype(np.float64).reshape(bodies, k, 3))
        out["w"].append(sim.angular_velocities().astype(np.float64).reshape(bodies, k, 3))
    return {key: np.array(v) for key, v in out.items()}


def largest_difference(e, r, radius, touching=None):
    """The largest |dv| [m/s] and |r dw| [m/s] between engine and reference samples (of the samples
    where ``touching``, (samples, K), if given; all samples else), over both bodies."""
    dv = np.abs(e["v"] - r["v"]).max(axis=(1, 3))
    dw = (np.abs(e["w"] - r["w"]).max(axis=3) * np.reshape(radius, (1, -1, 1))).max(axis=1)
    if touching is not None:
        dv, dw = dv[touching], dw[touching]
    return dv.max(), dw.max()


# --- (b) oblique impacts: the tangential damping gamma_t -----------------------------------------

R = 0.005  # [m]


@pytest.mark.parametrize("normal, tangential", [("hertz", "history"), ("linear", "history"),
                                                ("hertz", "history_stick"), ("linear", "history_stick"),
                                                ("hertz", "history_compressive"), ("hertz", "history_stick_compressive")])
def test_oblique_impacts_on_a_wall_match_reference(normal, tangential):
    """A 5 mm sphere hits a wall at 1 m/s at 5-75 deg from the normal (e = 0.5, mu = 0.3): the
    rebound velocity and spin equal the reference's to 1e-5 of the impact speed.

    The shape of Chung & Ooi's (2011) oblique-impact benchmarks: at small angles the contact
    sticks and the tangential spring-dashpot (S_t, gamma_t) sets the rebound, from about
    tan(theta) = 7/2 mu (1 + e) on it slides throughout. The reference is independent of the
    engine (module docstring); float32 leaves 7e-7 (both parts); gamma_t computed from S_n instead
    of S_t (10 % larger for Hertz at nu = 0.3, 41 % for this linear pair) moves the rebound by
    1.0e-2 (Hertz) and 3.9e-2 (linear).

    ``history_stick`` (issue 11, item 5: the dashpot while sticking only, LIGGGHTS' default) against
    the same reference with that branch, and the friction cap mu max(F_n, 0) (``_compressive``: e = 0.5
    leaves F_n < 0 near the end of each contact) likewise. Each variant's rebound differs from the
    variant that differs from it in one choice by 1e-3 to 1e-1 m/s in r w (checked below, 1e-3),
    a hundred times the tolerance, so each choice is pinned.
    """
    angles = np.radians([5.0, 15.0, 30.0, 45.0, 60.0, 75.0])
    k = len(angles)
    speed = 1.0
    start = np.zeros((k, 3))
    start[:, 2] = R + 0.7e-6  # the gap closes between two steps (see unequal_pair)
    velocity = speed * np.stack([np.sin(angles), 0 * angles, -np.cos(angles)], axis=1)
    law = Law(normal=normal, tangential=tangential, restitution=0.5, friction=0.3, stiffness_n=1e5,
              stiffness_t=5e4)
    a = Bodies(start, velocity, (0.0, 0.0, 0.0), R)
    dt, steps = 2e-6, 700
    r = Reference(law, dt, a, None).run(steps, 10)
    assert law.steps_sticking > 0 and law.steps_slipping > 0  # both branches of the cap ran
    other = {"history": "history_stick", "history_stick": "history", "history_compressive": "history",
             "history_stick_compressive": "history_stick"}[tangential]
    r_other = Reference(Law(normal=normal, tangential=other, restitution=0.5, friction=0.3, stiffness_n=1e5,
                            stiffness_t=5e4), dt, a, None).run(steps, 10)
    choice = np.abs(r_other["w"][-1] - r["w"][-1]).max() * R
    assert choice >= 1e-3 * speed, f"the two dashpot choices differ by only {choice:.3g} m/s"
    e = engine_run(engine(law, dt, a, None), steps, 10, 1, k)
    assert r["touch"].any(axis=0).all() and not r["touch"][-1].any()  # one whole impact each
    # the rebound: the normal speed ratio near e (a check of the reference; Hertz within 1 %)
    assert r["v"][-1, 0, :, 2] / -velocity[:, 2] == pytest.approx(0.5, rel=0.01)
    dv, dw = largest_difference(e, r, [R])
    assert dv <= 1e-5 * speed and dw <= 1e-5 * speed, f"|dv| {dv:.3g} m/s, |r dw| {dw:.3g} m/s"


def test_oblique_impacts_of_spinning_spheres_match_reference():
    """Two 5 mm spheres meet head-on at 1 m/s, both spinning at W about the same axis (contact
    points sliding past each other at 2 R W = 0.1-4 m/s; e = 0.5, mu = 0.3): velocities and spins
    after the impact equal the reference's to 1e-5 of the impact speed.

    The shape of Chung & Ooi's (2011) impacts of two spheres at constant normal and varying
    tangential velocity, from sticking to gross sliding. Float32 leaves 7e-7; gamma_t from S_n
    instead of S_t moves the results by 4.3e-3.
    """
    spins = np.array([10.0, 40.0, 100.0, 200.0, 400.0])
    k = len(spins)
    half = R + 0.5e-6
    w = np.stack([0 * spins, spins, 0 * spins], axis=1)
    a = Bodies(np.tile([0.0, 0.0, half], (k, 1)), (0.0, 0.0, -0.5), w, R)
    b = Bodies(np.tile([0.0, 0.0, -half], (k, 1)), (0.0, 0.0, 0.5), w, R)
    law = Law(restitution=0.5, friction=0.3)
    dt, steps = 2e-6, 500
    r = Reference(law, dt, a, b).run(steps, 10)
    e = engine_run(engine(law, dt, a, b), steps, 10, 2, k)
    assert r["touch"].any(axis=0).all() and not r["touch"][-1].any()
    dv, dw = largest_difference(e, r, [R, R])
    assert dv <= 1e-5 and dw <= 1e-5, f"|dv| {dv:.3g} m/s, |r dw| {dw:.3g} m/s"


# --- (a) the normal turns while the spring is loaded: xi rotated onto the tangent plane ----------

def test_sphere_rolling_off_a_sphere_matches_reference_and_rolling_solution():
    """A 5 mm sphere rolls off the top of a fixed 10 mm sphere (g = 9.81, mu = 1, e = 0.5,
    starting speeds v0 = 0.05, 0.1, 0.2 m/s, rolling).

    The contact normal turns by some 50 deg while the tangential spring carries the rolling
    friction 2/7 m g sin(phi). Checked:

    - against the reference, while in contact: overlap to 1e-8 m (0.3 % of the 3.4 um resting
      overlap; float32 leaves 1e-9 m), velocity and r w to 1e-4 sqrt(g L) = 3.8e-5 m/s (float32
      leaves 1e-6 m/s);
    - analytically, the normal force the overlap gives, 4/3 E* sqrt(R*) delta^1.5 - gamma_n v_n,
      against the one the circular path needs, m (g cos(phi) - v_t^2 / L), within 1 % for
      phi = 12-38 deg (before slip starts; the two agree to 0.3 %);
    - analytically, where it leaves: rolling without slip (I = 2/5 m r^2) leaves at
      cos(phi) = (10 + 7 v0^2 / (g L)) / 17, within 1 deg (it slips in the last few degrees).

    Without the rotation of xi, xi keeps a normal part ~ integral of xi_t dphi, a spurious pull
    of about 2/7 m g (1 - cos(phi)) along -n: the overlap grows by 8 % at 38 deg (2.8e-7 m from the
    reference), the force balance fails by 5-12 %, the velocity moves by 1e-3 m/s.
    """
    ra, rb, g = 0.005, 0.010, 9.81
    law = Law(restitution=0.5, friction=1.0)
    r_eff = ra * rb / (ra + rb)
    ma = 4.0 / 3.0 * math.pi * ra**3 * DENSITY
    resting = (3 * ma * g / (4 * law.e_star * math.sqrt(r_eff))) ** (2 / 3)
    length = ra + rb - resting  # L, centre to centre
    v0 = np.array([0.05, 0.1, 0.2])
    k = len(v0)
    zero = 0 * v0
    a = Bodies(np.tile([0.0, 0.0, length], (k, 1)), np.stack([v0, zero, zero], 1),
               np.stack([zero, v0 / ra, zero], 1), ra)  # rolling: the contact point at rest
    # b fixed and 1000 times denser: m* = m_a (1 - 1e-4), whichever mass a fixed sphere is given
    b = Bodies(np.zeros((k, 3)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), rb, density=1000 * DENSITY, fixed=True)
    dt, steps, every = 2e-5, 6000, 50
    r = Reference(law, dt, a, b, gravity=(0.0, 0.0, -g)).run(steps, every)
    e = engine_run(engine(law, dt, a, b, gravity=(0.0, 0.0, -g)), steps, every, 2, k)
    touching = r["touch"]
    assert touching[0].all() and not touching[-1].any()  # it left each sphere within the run

    def geometry(s):
        d = s["x"][:, 0] - s["x"][:, 1]
        dist = np.linalg.norm(d, axis=2)
        return d / dist[..., None], dist, ra + rb - dist

    n, dist, overlap = geometry(e)
    _, _, overlap_ref = geometry(r)
    assert np.abs(overlap - overlap_ref)[touching].max() <= 1e-8
    dv, dw = largest_difference(e, r, [ra, rb], touching)
    assert dv <= 1e-4 * math.sqrt(g * length) and dw <= 1e-4 * math.sqrt(g * length), f"|dv| {dv:.3g}, |r dw| {dw:.3g}"

    phi = np.arccos(np.clip(n[..., 2], -1, 1))
    v = e["v"][:, 0]
    v_n = np.einsum("ski,ski->sk", v, n)
    v_t2 = np.einsum("ski,ski->sk", v, v) - v_n**2
    delta = np.clip(overlap, 0, None)
    s_n = 2 * law.e_star * np.sqrt(r_eff * delta)
    m_eff = ma * b.mass / (ma + b.mass)
    gamma_n = -2 * math.sqrt(5 / 6) * law.beta * np.sqrt(s_n * m_eff)
    from_overlap = 4 / 3 * law.e_star * math.sqrt(r_eff) * delta**1.5 - gamma_n * v_n
    from_path = ma * (g * np.cos(phi) - v_t2 / dist)
    window = (phi > np.radians(12)) & (phi < np.radians(38))
    assert window.sum(axis=0).min() >= 5
    assert np.abs(from_overlap / from_path - 1)[window].max() <= 0.01

    last = [np.flatnonzero(overlap[:, j] > 0)[-1] for j in range(k)]  # then interpolated to overlap 0
    left = np.array([np.interp(0.0, overlap[[i + 1, i], j], phi[[i + 1, i], j]) for j, i in enumerate(last)])
    expected = np.arccos((10 + 7 * v0**2 / (g * length)) / 17)
    assert np.degrees(np.abs(left - expected)).max() <= 1.0, np.degrees([left, expected])


# --- (c) rolling torques between two spheres ----------------------------------------------------

RA, RB = 0.004, 0.007  # [m], unequal: a couple left by unequal arms would show


def unequal_pair(spins_a, spins_b, offset_z, speed=1.0):
    """Spheres a (4 mm) and b (7 mm) meeting along x at ``speed`` [m/s] with the given spins,
    b's centre ``offset_z`` [m] below a's line of travel, 53 um apart at the start (the gap closes
    between two steps: a contact that starts within rounding of a step boundary would start a step
    earlier or later in float32 than in float64)."""
    k = len(spins_a)
    offset = np.zeros((k, 3))
    offset[:, 2] = offset_z
    along = np.sqrt((RA + RB + 5.3e-5) ** 2 - offset[:, 2] ** 2)
    a = Bodies(np.stack([-along, 0 * along, 0 * along], 1) + offset / 2, (0.6 * speed, 0.0, 0.0), spins_a, RA)
    b = Bodies(-offset / 2, (-0.4 * speed, 0.0, 0.0), spins_b, RB)
    return a, b


@pytest.mark.parametrize("tangential", ["none", "history"])
@pytest.mark.parametrize("rolling", ["constant_torque", "constant_torque_liggghts", "epsd", "epsd2"])
def test_rolling_torques_between_unequal_spheres_match_reference(rolling, tangential):
    """Oblique impacts of a 4 mm and a 7 mm sphere at 1 m/s, both spinning about every axis
    (mu_r = 0.3, e = 0.5): velocities and r w of both spheres equal the reference's to 2e-5 m/s.

    The rolling torque acts on the rolling part of the relative spin (the twist about n is left
    alone) and on both spheres, equal and opposite (one arm R*). ``epsd2`` (LIGGGHTS: k_r = S_t R*^2,
    the stored torque kept in the world frame, no dashpot) runs both below and at its limit; with
    ``tangential = none`` it still reads S_t from the normal part. Spins of some 300-2000 rad/s
    change by about 150 rad/s through the rolling torque; float32 leaves at most 3e-6 m/s.
    Friction with these spins moves a and b apart along y by some 10 um during contact: too little
    for the float32 rounding of y (the systems sit up to 0.15 m out, see SPACING) to matter.
    The type A spins stay clear of the cap (|tau_r| <= I_c w / dt, I_c the centroidal moments in
    series; see the test of a spin on a wall below); EPSD runs both below its limit
    (loading, with the dashpot) and at it.
    """
    spins_a = np.array([[0.0, 600.0, 0.0], [300.0, -800.0, 200.0], [-400.0, 500.0, 300.0], [2000.0, 1500.0, -1000.0]])
    spins_b = np.array([[0.0, -300.0, 0.0], [-100.0, 400.0, 500.0], [200.0, -300.0, 0.0], [-500.0, 800.0, 300.0]])
    a, b = unequal_pair(spins_a, spins_b, np.array([0.0, 0.004, 0.006, 0.002]))
    law = Law(rolling=rolling, tangential=tangential, rolling_friction=0.3, friction=0.5, restitution=0.5)
    dt, steps = 5e-6, 200
    r = Reference(law, dt, a, b).run(steps, 10)
    e = engine_run(engine(law, dt, a, b), steps, 10, 2, len(spins_a))
    assert r["touch"].any(axis=0).all() and not r["touch"][-1].any()
    if rolling == "constant_torque":
        assert law.steps_spin_capped == 0
    elif rolling != "constant_torque_liggghts":  # (that one has no cap and no spring: nothing to count)
        assert law.steps_at_limit > 0 and law.steps_elastic > 0
    dv, dw = largest_difference(e, r, [RA, RB])
    assert dv <= 2e-5 and dw <= 2e-5, f"|dv| {dv:.3g} m/s, |r dw| {dw:.3g} m/s"


def test_constant_torque_between_unequal_spheres_analytic():
    """Type A between a 4 mm and a 7 mm sphere, head-on at 0.5-2 m/s, spinning about y
    (perpendicular to n), no friction and no damping (e = 1, so F_n >= 0 throughout):
    I_a dw_a = -mu_r R* J_n y and I_b dw_b = +mu_r R* J_n y, with J_n = m_a |dv_a| the normal
    impulse, to 1e-4.

    Exact for the discrete steps too (the torque is mu_r R* F_n every step); float32 leaves 1e-5
    (the spin of b, 500 rad/s, changes by 10 rad/s). The arms r - delta/2 of each sphere (before the
    fix) give 1.56 and 2.73 times these.
    """
    speeds = np.array([0.5, 1.0, 2.0])
    spin_a, spin_b = np.array([[0.0, 800.0, 0.0]]), np.array([[0.0, -500.0, 0.0]])
    law = Law(rolling="constant_torque", tangential="none", rolling_friction=0.3, restitution=1.0)
    dt, steps = 5e-6, 300
    results = []
    for speed in speeds:  # one run each: the speeds differ
        a, b = unequal_pair(spin_a[:1], spin_b[:1], np.zeros(1), speed)
        sim = engine(law, dt, a, b)
        sim.step(steps)
        x = sim.positions()
        assert np.linalg.norm(x[0] - x[1]) > RA + RB  # apart again
        results.append((sim.velocities()[0], sim.angular_velocities(), a, b))
    r_eff = RA * RB / (RA + RB)
    for (va, w, a, b), speed in zip(results, speeds):
        impulse = a.mass * abs(va[0] - 0.6 * speed)
        assert impulse == pytest.approx(2 * a.mass * b.mass / (a.mass + b.mass) * speed, rel=1e-3)  # e = 1
        expected = 0.3 * r_eff * impulse
        assert a.inertia * (w[0, 1] - 800.0) == pytest.approx(-expected, rel=1e-4)
        assert b.inertia * (w[1, 1] + 500.0) == pytest.approx(expected, rel=1e-4)
        assert np.abs(w[:, [0, 2]]).max() < 1e-3  # the torque stays about y


def test_constant_torque_brings_a_spin_on_a_wall_to_rest():
    """A 5 mm sphere resting on a frictionless wall, spinning at w0 = 1 rad/s about a horizontal
    axis, type A with mu_r = 0.3: the torque mu_r m g r stops the spin at
    t* = I w0 / (mu_r m g r) = 0.68 ms (34 steps) and it stays at rest: |w| <= 1e-3 w0 from 3 t* on.

    With the cap taken on I_r = I + m r^2 (3.5 times the inertia I the torque turns in a step) the
    spin flipped between about +0.009 and -0.02 rad/s every step from 2 t* on, for ever; the cap is
    now taken on the centroidal I, and the spin comes to rest.
    """
    g = 9.81
    mass = 4.0 / 3.0 * math.pi * R**3 * DENSITY
    law = Law(rolling="constant_torque", tangential="none", rolling_friction=0.3)
    resting = (3 * mass * g / (4 * law.e_star * math.sqrt(R))) ** (2 / 3)
    a = Bodies(np.array([[0.0, 0.0, R - resting]]), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), R)
    dt = 2e-5
    sim = engine(law, dt, a, None, gravity=(0.0, 0.0, -g))
    t_stop = 0.4 * R * 1.0 / (0.3 * g)
    sim.step(int(3 * t_stop / dt))
    spins = []
    for _ in range(20):
        sim.step(1)
        spins.append(np.linalg.norm(sim.angular_velocities()[0]))
    assert max(spins) <= 1e-3
