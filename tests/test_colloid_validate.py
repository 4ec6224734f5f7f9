"""Long physics validations of the colloid coupling (issue 4, SPEC §4); run with ``pytest -m validate -s``.

MPCD units m = kBT = 1, lc = 1, n = 10, MPC-AT+a.  Each test prints its figures (value ± standard
error from a blocking analysis, expected value, deviation, CPU and wall seconds) and asserts

    |deviation| < tolerance + 2σ   and   σ well below the tolerance,

with the issue's tolerance (0 for equipartition: "within error", there 3σ).

1. Equipartition of a free sphere (a = 2, box 12³) in a fluid at rest.  Total momentum of fluid +
   sphere is conserved and is not zero (the fluid removed from the sphere's volume carried some), so
   the thermal velocity is V − V_cm with V_cm = P_tot / M_tot.  With P_tot fixed, the canonical
   distribution of the relative motion gives exactly
       ⟨M |V − V_cm|² / 2⟩ = (3/2) kBT (1 − M / M_tot),   M_tot = N m + M
   (here M / M_tot ≈ 1.9 %).  Angular momentum is not conserved in a periodic box (streaming across
   the boundary), so ⟨I ω² / 2⟩ = (3/2) kBT with no correction.

2. Drag on a fixed sphere (a = 2, box 12³, volume fraction c = 4πa³/3L³ ≈ 0.019) in a flow driven
   by a body force g along x.  Hasimoto (1959) / Sangani & Acrivos (1982) give for a simple cubic
   array F = 6πηaUK(c) with
       1/K = 1 − 1.7601 c^{1/3} + c − 1.5593 c² + 3.9799 c^{8/3} − 3.0734 c^{10/3} + …
   (K(0.027) = 2.004 from the series, 2.008 in Zick & Homsy 1982), where U is the superficial
   velocity (volume flux per unit area = the fluid velocity averaged over the whole cell with zero
   inside the sphere), and F is the force for a flow driven by a mean pressure gradient G = F / L³.
   A uniform body force ρg on the fluid only is the same Stokes problem with the modified pressure
   p' = p − ρ g x, but the force on the sphere then lacks the "buoyancy" ρ g V_s of the pressure
   gradient over its volume: F_Hasimoto = F_sphere + ρ g V_s (= ρ g L³ up to the particle count).
   F_sphere (bounce-back + ghosts) must balance the drive N m g in steady state.  Measured:
   U = (P_x / N m)(1 − c) from the fluid momentum, η = ρν with ν from
   `calibrate_viscosity`.  Also reported: the hydrodynamic radius a_h that makes the series exact.

3. Rotation in shear: a "constrained" sphere (x, y fixed, free along z and in rotation) at the node
   y = 0 of the Kolmogorov flow u_x = A sin(ky).  The local shear rate is Ak, Faxén's second law
   for homogeneous Stokes flow gives ω_z = −Ak/2.  The Kolmogorov flow is not homogeneous: the body
   force f = ηk²A sin(ky) x̂ acts on the fluid but not inside the sphere.  Torque balance with
   u = u∞ + u' (u' a homogeneous Stokes flow outside the sphere with u' = ω×r − u∞ on it, torque
   −3η∮ n×u' dS by the reciprocal theorem with the rotlet) plus the torque of the undisturbed stress
   on the sphere's surface (−∫_V r×f dV) gives exactly
       8πηa³ ω_z = ηAk (−3∫_V cos(ky) dV + k∫_V y sin(ky) dV) = −4πηa² A sin(ka)
       ⇒ ω_z = −(Ak/2) · sin(ka)/(ka)
   (the surface average of the undisturbed vorticity; → Faxén for ka → 0).  A is measured with
   `shear_mode` in the same run.  Sizes keep the known systematic effects small: ka = 0.39
   (correction 2.5 %, included), particle Reynolds number γa²/ν ≈ 0.5 (inertial reduction
   0.0385 Re^{3/2} ≈ 1.3 %, Lin, Peery & Schowalter 1970), stresslet images in the plane y = 0 about
   11.3 (a/L)³ ≈ 2 % (not included), Lx = Lz < Ly so that the flow is stable (Meshalkin–Sinai).
"""

import math
import time
import warnings

import numpy as np
import pytest

import mpcflow
from mpcflow.params import calibrate_viscosity
from mpcflow.stats import autocorrelation_time, blocking_analysis

pytestmark = pytest.mark.validate

THREADS = 2


class _Clock:
    def __enter__(self):
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.cpu = time.process_time() - self.cpu0
        self.wall = time.perf_counter() - self.wall0


def _blocked(series):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = blocking_analysis(np.asarray(series, dtype=float))
    return b


def _line(name, value, error, expected):
    dev = value / expected - 1.0
    return (f"  {name}: {value:.5g} ± {error:.2g}  expected {expected:.5g}  "
            f"deviation {100 * dev:+.2f} % = {(value - expected) / error:+.1f} σ")


# --------------------------------------------------------------------------------------------------
# 1. Equipartition
# --------------------------------------------------------------------------------------------------

def test_equipartition_of_a_free_sphere():
    L, a, warmup, steps = 12, 2.0, 500, 50000
    p = mpcflow.Params(lc=1.0, n=10, dt=0.1)
    with _Clock() as clock:
        fl = mpcflow.Fluid.periodic_box(p, box=(L, L, L), seed=20240604, rule="at+a",
                                        threads=THREADS)
        fl.add_colloid(a, position=(L / 2, L / 2, L / 2), mode="free")
        c = fl.colloid()
        M, I = c["mass"], c["inertia"]
        N = fl.particle_count
        p_tot = fl.momentum() + M * c["velocity"]
        m_tot = N * p.m + M
        v_cm = p_tot / m_tot
        fl.step(warmup)
        vel = np.empty((steps, 3))
        omg = np.empty((steps, 3))
        for i in range(steps):
            fl.step(1)
            s = fl.colloid()
            vel[i] = s["velocity"]
            omg[i] = s["omega"]
        c = fl.colloid()
        p_end = fl.momentum() + M * c["velocity"]
        temperature = fl.temperature()
    kt = p.kbt
    trans = _blocked(0.5 * M * ((vel - v_cm) ** 2).sum(axis=1))
    rot = _blocked(0.5 * I * (omg ** 2).sum(axis=1))
    exp_trans = 1.5 * kt * (1.0 - M / m_tot)
    exp_rot = 1.5 * kt
    drift = np.abs(p_end - p_tot).max() / max(np.abs(p_tot).max(), math.sqrt(N))
    print(f"\nequipartition: a = {a}, box {L}^3, N = {N}, M = {M:.2f}, M/M_tot = {M / m_tot:.4f}, "
          f"|V_cm| = {np.linalg.norm(v_cm):.2e}, {steps} steps after {warmup}, "
          f"fluid T = {temperature:.4f}, momentum drift {drift:.1e}")
    print(_line("<M|V-Vcm|^2/2>", trans.mean, trans.error, exp_trans)
          + f"  (vs 3/2 without the finite-system factor: {100 * (trans.mean / 1.5 - 1):+.2f} %,"
          f" tau_int {trans.tau_int:.1f} steps)")
    print(_line("<I w^2/2>     ", rot.mean, rot.error, exp_rot)
          + f"  (tau_int {rot.tau_int:.1f} steps)")
    print(f"  cpu {clock.cpu:.0f} s, wall {clock.wall:.0f} s")
    assert drift < 1e-9
    assert trans.converged and rot.converged
    # The errors are small enough to see a 3 % deviation.
    assert trans.error < 0.01 * exp_trans and rot.error < 0.01 * exp_rot
    assert abs(trans.mean - exp_trans) < 3 * trans.error, "translational equipartition"
    assert abs(rot.mean - exp_rot) < 3 * rot.error, "rotational equipartition"


# --------------------------------------------------------------------------------------------------
# 2. Drag on a fixed sphere in a periodic array (Hasimoto)
# --------------------------------------------------------------------------------------------------

def hasimoto_denominator(c):
    """1/K(c) for a simple cubic array, Hasimoto (1959) with Sangani & Acrivos' (1982) terms."""
    return (1.0 - 1.7601 * c ** (1.0 / 3.0) + c - 1.5593 * c ** 2
            + 3.9799 * c ** (8.0 / 3.0) - 3.0734 * c ** (10.0 / 3.0))


def hydrodynamic_radius(force, eta, u, volume):
    """The radius a_h with 6πη a_h U K(c(a_h)) = force (bisection; the left side grows with a_h)."""
    def f(r):
        c = 4.0 / 3.0 * math.pi * r ** 3 / volume
        return 6.0 * math.pi * eta * r * u / hasimoto_denominator(c) - force
    lo, hi = 1e-3, 0.45 * volume ** (1.0 / 3.0)
    assert f(lo) < 0 < f(hi)
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_hasimoto_series_matches_zick_and_homsy():
    # K(c) of Zick & Homsy (1982, Table 2) for a simple cubic array at c = 0.027 and 0.064.
    assert abs(1.0 / hasimoto_denominator(0.027) / 2.008 - 1) < 0.005
    assert abs(1.0 / hasimoto_denominator(0.064) / 2.810 - 1) < 0.01


def test_drag_on_a_fixed_sphere_in_a_periodic_array():
    # The mean flow relaxes in τ = M_f/ζ ≈ 65 time units at L = 12 (≈ 30 at L = 10): 24000 time
    # units are ≈ 370 τ, about what the blocking analysis needs for its plateau (the viscosity
    # calibration's 400 τ); with 12000 the runs scattered by about twice their stated errors
    # (−5.2 ± 2.6, −10.7 ± 1.5, −9.2 ± 1.6, −13.9 ± 1.7 % from Hasimoto's drag).  The design Re is below 0.5 because the measured drag is lower than the
    # design value (a_h < a), so U comes out ≈ 10 % larger.
    L, a, reynolds = 12, 2.0, 0.42
    warmup, steps, every = 2000, 240000, 10
    p = mpcflow.Params(lc=1.0, n=10, dt=0.1)
    with _Clock() as clock:
        cal = calibrate_viscosity(p, "at+a", seed=4, threads=THREADS)
        nu, nu_err = cal.viscosity, cal.viscosity_error
        rho = p.density
        eta = rho * nu
        volume = float(L ** 3)
        v_s = 4.0 / 3.0 * math.pi * a ** 3
        c = v_s / volume
        K = 1.0 / hasimoto_denominator(c)
        u_design = reynolds * nu / (2 * a)
        g = u_design * 6 * math.pi * eta * a * K / (rho * volume)
        fl = mpcflow.Fluid.periodic_box(p, box=(L, L, L), seed=31, rule="at+a", body_force=(g, 0, 0),
                                        threads=THREADS)
        fl.add_colloid(a, position=(L / 2, L / 2, L / 2), mode="fixed")
        N = fl.particle_count
        # Start near the steady mean flow.
        v = fl.velocities()
        v[:, 0] += u_design / (1 - c)
        fl.set_velocities(v)
        fl.step(warmup)
        fl.reset_colloid_record()
        px0 = fl.momentum()[0]
        px = np.empty(steps // every)
        for i in range(px.size):
            fl.step(every)
            px[i] = fl.momentum()[0]
        rec = fl.colloid_record()
    T = rec["steps"] * p.dt
    f_sphere = (rec["stream_momentum"] + rec["collide_momentum"]) / T
    drive = N * p.m * g
    # The balance F_sphere = N m g − dP/dt holds exactly on average; the mean rate of change of
    # the fluid momentum over the run is (P_end − P_start)/T with error √(2 N m kBT)/T.
    balance_err = math.sqrt(2 * N * p.m * p.kbt) / T
    u_series = px / (N * p.m) * (1 - c)
    u_b = _blocked(u_series)
    # The larger of the blocking error and Sokal's windowed autocorrelation estimate.
    u_ac = autocorrelation_time(u_series)
    u, u_err = u_b.mean, max(u_b.error, u_ac.error_of_mean)
    f_h = f_sphere[0] + rho * g * v_s
    stokes = 6 * math.pi * eta * a * u * K
    ratio = f_h / stokes
    ratio_err = ratio * math.hypot(u_err / u, nu_err / nu)
    a_h = hydrodynamic_radius(f_h, eta, u, volume)
    a_h_err = 0.5 * abs(hydrodynamic_radius(f_h * (1 + ratio_err), eta, u, volume)
                        - hydrodynamic_radius(f_h * (1 - ratio_err), eta, u, volume))
    re = 2 * a * u / nu
    print(f"\ndrag: a = {a}, box {L}^3, c = {c:.4f}, K(c) = {K:.4f}, N = {N}, g = {g:.4e}, "
          f"{steps} steps after {warmup}")
    print(f"  nu = {nu:.4f} ± {nu_err:.4f} (formula {p.kinematic_viscosity('at+a'):.4f}), "
          f"eta = {eta:.3f}; Re = 2aU/nu = {re:.3f}")
    print(f"  F_sphere = {f_sphere[0]:.4f} (y {f_sphere[1]:+.3f}, z {f_sphere[2]:+.3f}), "
          f"drive N m g = {drive:.4f}, dP/dt = {(px[-1] - px0) / T:+.4f} ± {balance_err:.4f}")
    print(f"  U (superficial) = {u:.5f} ± {u_err:.5f} (blocking {u_b.error:.5f}, plateau "
          f"{u_b.converged}; Sokal tau_int {u_ac.tau_int:.1f} ± {u_ac.tau_int_err:.1f} samples of "
          f"{every} steps, window {u_ac.window} of {u_series.size}), interstitial {u / (1 - c):.5f}")
    print(_line("F_Hasimoto = F_sphere + rho g V_s", f_h, ratio_err * f_h, stokes)
          + "  (6 pi eta a U K)")
    print(f"  F_sphere / (6 pi eta a U K) = {f_sphere[0] / stokes:.4f} (without the V_s term); "
          f"unbounded Stokes 6 pi eta a U = {6 * math.pi * eta * a * u:.4f}")
    print(f"  implied hydrodynamic radius a_h = {a_h:.3f} ± {a_h_err:.3f} (a = {a})")
    print(f"  cpu {clock.cpu:.0f} s, wall {clock.wall:.0f} s (calibration {cal.wall_seconds:.0f} s)")
    assert cal.converged
    assert u_series.size > 50 * u_ac.tau_int and u_ac.window < u_series.size / 20
    assert re <= 0.5
    # Momentum balance: what the drive puts in, the sphere takes out.
    assert abs(f_sphere[0] + (px[-1] - px0) / T - drive) < 4 * balance_err + 1e-9 * drive
    assert ratio_err < 0.03
    # Hasimoto's drag at a hydrodynamic radius a_h that differs from the bounce-back radius a by a
    # fraction of a cell (MPCD resolves the no-slip surface to within about a cell: a_h ≈ a − 0.1
    # to 0.17 lc in the runs so far, with either generator). This is the model's error, not noise,
    # so the bound is a third of a cell beyond three standard errors.
    assert abs(a_h - a) < p.lc / 3 + 3 * a_h_err, "Hasimoto drag at a hydrodynamic radius near a"


# --------------------------------------------------------------------------------------------------
# 3. Rotation at half the shear rate
# --------------------------------------------------------------------------------------------------

def faxen_rotation_in_kolmogorov_flow(amplitude, k, a):
    """ω_z of a torque-free sphere at the node y = 0 of u_x = A sin(ky) with the body force acting
    on the fluid outside the sphere only (module docstring): −(A k / 2) sin(ka)/(ka)."""
    return -0.5 * amplitude * k * math.sin(k * a) / (k * a)


def test_sphere_in_shear_rotates_at_half_the_shear_rate():
    Lx, Ly, a = 12, 24, 1.5
    dt, amplitude = 0.05, 0.55
    warmup, steps, every = 1000, 40000, 10
    p = mpcflow.Params(lc=1.0, n=10, dt=dt)
    k = 2 * math.pi / Ly
    # Drive with the formula ν lowered by the typical 4 %; A itself is measured.
    nu_guess = 0.96 * p.kinematic_viscosity("at+a")
    force = nu_guess * k * k * amplitude
    with _Clock() as clock:
        fl = mpcflow.Fluid.periodic_box(p, box=(Lx, Ly, Lx), seed=77, rule="at+a",
                                        kolmogorov=(force, k), threads=THREADS)
        fl.add_colloid(a, position=(Lx / 2, 0.0, Lx / 2), mode="constrained")
        x, v = fl.positions(), fl.velocities()
        v[:, 0] += amplitude * np.sin(k * x[:, 1])
        fl.set_velocities(v)
        fl.step(warmup)
        wz = np.empty(steps)
        amp = np.empty(steps // every)
        for i in range(amp.size):
            for j in range(every):
                fl.step(1)
                wz[i * every + j] = fl.colloid()["omega"][2]
            amp[i] = fl.shear_mode(k)[0]
        col = fl.colloid()
    w_b, a_b = _blocked(wz), _blocked(amp)
    # The mode relaxes in 1/(νk²) ≈ 40 samples: the run is ≈ 100 relaxation times, a little short
    # for the blocking plateau of A; its error (0.3 %, negligible next to that of ω) is doubled then.
    A, A_err = a_b.mean, a_b.error * (1.0 if a_b.converged else 2.0)
    expected = faxen_rotation_in_kolmogorov_flow(A, k, a)
    ratio = w_b.mean / expected
    ratio_err = abs(ratio) * math.hypot(w_b.error / w_b.mean, A_err / A)
    nu_flow = force / (k * k * A)
    shear = A * k
    print(f"\nshear: a = {a}, box ({Lx}, {Ly}, {Lx}), dt = {dt}, N = {fl.particle_count}, "
          f"k a = {k * a:.3f}, {steps} steps after {warmup}")
    print(f"  A = {A:.5f} ± {A_err:.5f} (plateau {a_b.converged}; nu from the mode {nu_flow:.4f}), shear rate Ak = "
          f"{shear:.5f}, Re_p = Ak a^2/nu = {shear * a * a / nu_flow:.3f}, "
          f"Re_mode = A/(nu k) = {A / (nu_flow * k):.2f}")
    print(_line("omega_z", w_b.mean, w_b.error, expected)
          + f"  (-(Ak/2) sin(ka)/(ka); plain -Ak/2 = {-shear / 2:.5f}: "
            f"{100 * (w_b.mean / (-shear / 2) - 1):+.2f} %; tau_int {w_b.tau_int:.1f} steps)")
    print(f"  omega_z / expected = {ratio:.4f} ± {ratio_err:.4f}; sphere y = {col['position'][1]:.3g},"
          f" omega_x, omega_y = {col['omega'][0]:+.3f}, {col['omega'][1]:+.3f} (last)")
    print(f"  cpu {clock.cpu:.0f} s, wall {clock.wall:.0f} s")
    assert w_b.converged
    assert col["position"][1] == 0.0 and col["velocity"][0] == 0.0 and col["velocity"][1] == 0.0
    assert ratio_err < 0.025
    assert abs(ratio - 1) < 0.05 + 2 * ratio_err, "rotation at half the shear rate"


# --------------------------------------------------------------------------------------------------
# 4. Lift force and axial velocity of a constrained sphere in the channel
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("r_over_R, region", [(0.2, "axis"), (0.65, "wall")], ids=["near-axis", "near-wall"])
def test_lift_near_the_wall_points_inwards_and_the_sphere_lags_the_flow(r_over_R, region):
    # A reduced channel (R = 12 lc, L = 2R) at Re = 20, a/R = 0.3 (Re = 20 needs R = 12 at lc = 1 to
    # keep Ma = 0.26 < 0.3; the R = 10 would need Ma = 0.32).  Paper Fig. 9: the lift on a
    # sphere near the wall points inwards (f < 0, diverging at contact); Fig. 11: the sphere moves
    # slower than the undisturbed flow at its centre, v_z < u_z(r) (Faxén's a²/6 ∇²u alone gives
    # 1 − v_z/u_z = (2/3)(a/R)²/(1 − (r/R)²) ≥ 6 %).  Both are asserted at >= 3 standard errors.
    #
    # Near the axis the outward inertial lift is ~ ρ U² a⁴/R² c_L ≈ 0.1–0.2 here (c_L ≈ 0.05–0.1),
    # far below the thermal noise of the held sphere, σ_f = (2 kBT ζ / T)^½ ≈ 0.5 after T = 4000
    # (40 000 steps): resolving it at 3σ takes ~100× longer (the paper's runs took 160 h).  There the
    # test asserts that no spurious lift appears (|f| < 3σ; the storage-order bias of an earlier
    # engine gave 3σ at Re = 1) and the lag.
    from mpcflow.colloid import run_constrained

    res = run_constrained(reynolds=20, a_over_R=0.3, r_over_R=r_over_R, radius=12, length=24, lc=1.0,
                          steps=40000, warmup=3000, sample_every=100, seed=5, threads=THREADS)
    d = res.setup.design
    u_local = d.max_velocity * (1 - r_over_R**2)
    f, f_err = res.lift_force, res.lift_force_error
    v, v_err = res.axial_velocity, res.axial_velocity_error
    print("\n" + res.summary())
    print(f"  lift / error = {f / f_err:+.1f} σ; (u(r) − v_z) / error = {(u_local - v) / v_err:+.1f} σ, "
          f"u(r) = {u_local:.4f}")
    if region == "wall":
        assert f < -3 * f_err, "the lift near the wall points inwards"
    else:
        assert abs(f) < 3 * f_err and f_err < 1.0, "no spurious lift near the axis"
    assert u_local - v > 3 * v_err, "the sphere lags the local flow"
    assert v > 0.5 * u_local, "the sphere is carried by the flow"


def test_lift_between_the_axis_and_the_equilibrium_points_outwards():
    # The outward inertial lift inside the equilibrium radius, resolved with a long run: a/R = 0.3 at
    # r/R = 0.3, R = 12, Re = 20, with the pressure-gradient force M g on the sphere (true neutral
    # buoyancy: no lag-induced lift towards the axis mixed in), 400 000 steps (30-60 minutes on 2
    # cores).  Measured: f = 0.88 ± 0.18 (+4.9 σ, session 18, 61 min on the Intel guest); earlier
    # engines gave 0.53 ± 0.17 (+3.2 σ), 0.77 ± 0.17 and 1.16 ± 0.19, against the thermal noise of
    # the held sphere.
    # The run is deterministic (seed, any thread count), so it gives the same figures when repeated.
    from mpcflow.colloid import run_constrained

    res = run_constrained(reynolds=20, a_over_R=0.3, r_over_R=0.3, radius=12, length=24, lc=1.0,
                          steps=400000, warmup=3000, sample_every=100, seed=5, neutral_buoyancy=True,
                          threads=THREADS)
    f, f_err = res.lift_force, res.lift_force_error
    print("\n" + res.summary())
    print(f"  lift / error = {f / f_err:+.2f} σ")
    assert f > 3 * f_err, "the lift inside the equilibrium radius points outwards"
