"""The colloid through the Python API: conservation with a moving, rotating sphere, no fluid inside
the sphere, no overlap with the wall, the three modes, bad input (issue 4)."""

import numpy as np
import pytest

import mpcflow
from mpcflow import Fluid, Params

P = Params(lc=1.0, n=10, dt=0.1)


def box_with_sphere(mode="free", seed=3, box=(10.0, 10.0, 10.0), radius=2.0, **kw):
    fl = Fluid.periodic_box(P, box=box, seed=seed, **kw)
    fl.add_colloid(radius, position=(5.0, 4.0, 6.0), mode=mode)
    return fl


def total_momentum(fl):
    c = fl.colloid()
    return fl.momentum() + c["mass"] * c["velocity"]


def nearest_distance(fl):
    c = fl.colloid()
    x = fl.positions()
    d = x - c["position"]
    if fl.scene == "box":
        d -= np.array(fl.box) * np.round(d / np.array(fl.box))
    else:
        d[:, 2] -= fl.length * np.round(d[:, 2] / fl.length)
    return np.sqrt((d**2).sum(axis=1)).min()


def test_fluid_plus_moving_rotating_sphere_conserve_momentum():
    fl = box_with_sphere()
    fl.set_colloid_motion((0.08, -0.05, 0.03), omega=(0.05, 0.02, -0.04))
    v = fl.velocities()
    v += np.array([0.1, 0.0, -0.05])  # a net drift, so that the total is not zero
    fl.set_velocities(v)
    p0 = total_momentum(fl)
    for _ in range(10):
        fl.step(30)
        assert np.linalg.norm(total_momentum(fl) - p0) <= 1e-9 * np.linalg.norm(p0)
    rec = fl.colloid_record()
    assert rec["steps"] == 300 and np.linalg.norm(rec["stream_momentum"]) > 0


def test_no_fluid_particle_is_ever_inside_the_sphere():
    fl = box_with_sphere(radius=2.5)
    fl.set_colloid_motion((0.3, 0.2, -0.25), omega=(0.3, -0.2, 0.1))  # fast: many contacts per step
    a = fl.colloid()["radius"]
    for _ in range(100):
        fl.step(1)
        assert nearest_distance(fl) >= a * (1 - 1e-12)


def test_fluid_is_removed_from_inside_the_sphere_at_density_n():
    fl = Fluid.periodic_box(P, box=(10, 10, 10), seed=1)
    n0 = fl.particle_count
    fl.add_colloid(3.0, position=(5, 5, 5))
    removed = n0 - fl.particle_count
    expect = 10 * 4 / 3 * np.pi * 27
    assert abs(removed - expect) < 5 * np.sqrt(expect)
    assert nearest_distance(fl) >= 3.0


def test_free_sphere_in_the_channel_never_overlaps_the_wall():
    fl = Fluid.channel(P, radius=6.0, length=8.0, seed=2, body_force=1e-3)
    a = 2.0
    fl.add_colloid(a, position=(6.0 - a, 0.0, 4.0), mode="free")  # touching the wall
    fl.set_colloid_motion((0.2, 0.05, 0.0), omega=(0.0, 0.0, 0.1))  # moving into it
    worst = 0.0
    for _ in range(200):
        fl.step(1)
        c = fl.colloid()
        worst = max(worst, np.hypot(*c["position"][:2]))
        x = fl.positions()
        assert np.hypot(x[:, 0], x[:, 1]).max() <= fl.radius
        assert nearest_distance(fl) >= a * (1 - 1e-12)
    assert worst <= fl.radius - a + 1e-12
    assert np.linalg.norm(fl.colloid_record()["wall_contact"]) > 0


def test_channel_momentum_balance_with_a_free_sphere():
    g = 2e-3
    fl = Fluid.channel(P, radius=6.0, length=8.0, seed=4, body_force=g)
    fl.add_colloid(2.0, position=(1.0, -0.5, 4.0), mode="free")
    p0 = total_momentum(fl)
    steps = 200
    fl.step(steps)
    up = fl.wall_uptake()
    rec = fl.colloid_record()
    drive = np.array([0.0, 0.0, fl.particle_count * g * P.dt * steps])
    balance = total_momentum(fl) + up["bounce"] + up["ghosts"] + rec["wall_contact"] - p0 - drive
    assert np.linalg.norm(balance) <= 1e-9 * fl.particle_count


def test_constrained_sphere_moves_only_along_the_axis_and_records_the_lift():
    fl = Fluid.channel(P, radius=6.0, length=8.0, seed=5, body_force=2e-3)
    fl.add_colloid(2.0, position=(2.0, 1.0, 4.0), mode="constrained")
    fl.step(300)
    c = fl.colloid()
    assert c["position"][0] == 2.0 and c["position"][1] == 1.0
    assert c["velocity"][0] == 0.0 and c["velocity"][1] == 0.0
    rec = fl.colloid_record()
    assert rec["displacement"][2] > 0  # carried along by the flow
    assert np.all(rec["displacement"][:2] == 0)
    assert np.isfinite(rec["radial"]) and np.linalg.norm(rec["constraint_momentum"][:2]) > 0
    assert np.linalg.norm(c["omega"]) > 0


def test_fixed_sphere_neither_moves_nor_rotates_and_takes_the_drive():
    fl = box_with_sphere(mode="fixed", body_force=(2e-3, 0, 0))  # body force on the fluid
    p0 = fl.momentum()  # not zero: the fluid removed from inside the sphere carried some
    fl.step(200)
    c = fl.colloid()
    assert np.all(c["velocity"] == 0) and np.all(c["omega"] == 0)
    assert np.allclose(c["position"], (5.0, 4.0, 6.0))
    rec = fl.colloid_record()
    # Momentum bookkeeping: the fluid's gain equals the drive minus what the fixed sphere absorbed.
    drive = fl.particle_count * 2e-3 * P.dt * 200
    absorbed = rec["stream_momentum"] + rec["collide_momentum"]
    assert abs(fl.momentum()[0] - p0[0] + absorbed[0] - drive) < 1e-9 * fl.particle_count


def test_same_seed_same_bits_with_a_colloid_for_one_and_two_threads():
    runs = []
    for t in (1, 2):
        fl = Fluid.channel(P, radius=5.0, length=6.0, seed=9, body_force=1e-3, threads=t)
        fl.add_colloid(1.5, position=(1.0, 0.5, 3.0))
        fl.step(60)
        runs.append((fl.velocities(), fl.colloid()["velocity"], fl.colloid()["omega"]))
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_bad_colloid_input():
    fl = Fluid.channel(P, radius=5.0, length=6.0, seed=1)
    with pytest.raises(mpcflow.ParameterError, match=r"colloid position.*R - a"):
        fl.add_colloid(2.0, position=(3.5, 0.0, 1.0))
    with pytest.raises(mpcflow.ParameterError, match="colloid radius"):
        fl.add_colloid(6.0)
    with pytest.raises(mpcflow.ParameterError, match="mode"):
        fl.add_colloid(1.0, mode="spinning")
    halves = Fluid.channel(P, radius=5.0, length=6.0, seed=1, bounce="halves")
    with pytest.raises(mpcflow.ParameterError, match="bounce"):
        halves.add_colloid(1.0)
    fl.add_colloid(1.0)
    with pytest.raises(mpcflow.StateError, match="one is supported"):
        fl.add_colloid(1.0)
    late = Fluid.periodic_box(P, box=(6, 6, 6), seed=1)
    late.step(1)
    with pytest.raises(mpcflow.StateError, match="before the first step"):
        late.add_colloid(1.0)
    bare = Fluid.periodic_box(P, box=(6, 6, 6), seed=1)
    assert bare.colloid() is None
    with pytest.raises(mpcflow.StateError, match="no colloid"):
        bare.set_colloid_motion((0, 0, 0))


def test_constrained_and_free_scenes_run_and_report():
    import warnings

    from mpcflow.colloid import run_constrained, run_free

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_constrained(10, 0.3, 0.4, radius=5, length=10, lc=1.0, steps=800, warmup=100,
                              sample_every=40, seed=2)
        free = run_free(10, 0.3, 0.4, radius=5, length=10, lc=1.0, steps=600, warmup=100,
                        sample_every=50, seed=2)
    assert res.samples == 20 and res.lift_series.shape == (20,)
    assert np.isfinite(res.lift_force) and res.lift_force_error > 0
    # Carried by the flow, slower than the fluid at its centre (paper Fig. 11: v_z/u(r) < 1).
    u_local = res.setup.design.max_velocity * (1 - 0.4**2)
    assert 0 < res.axial_velocity < 1.2 * u_local
    assert free.r.shape == (12,) and np.all(free.r <= 5 * (1 - 0.3) + 1e-12)
    assert np.all(np.diff(free.time) > 0) and free.cpu_seconds > 0


@pytest.mark.parametrize("kw, match", [
    (dict(a_over_R=1.2), "a_over_R"),
    (dict(r_over_R=0.8), "r_over_R"),
    (dict(steps=10), "steps"),
])
def test_bad_scene_input(kw, match):
    from mpcflow.colloid import run_constrained

    args = dict(reynolds=10, a_over_R=0.3, r_over_R=0.4, radius=5, length=10, lc=1.0, steps=800,
                sample_every=40)
    args.update(kw)
    with pytest.raises(mpcflow.ParameterError, match=match):
        run_constrained(**args)


def test_colloid_crossing_the_channel_in_one_step_is_an_error():
    # Regression (found by the stability matrix): a sphere moving by more than the channel's room in
    # one step used to escape; it must stop with an error instead.
    fl = Fluid.channel(P, radius=4.0, length=6.0, seed=1, body_force=0.0)
    fl.add_colloid(1.0, position=(0.0, 0.0, 3.0), mode="free")
    fl.set_colloid_motion((70.0, 0.0, 0.0))  # |V| dt = 7 lc: across the room R - a = 3 either way
    with pytest.raises(mpcflow.NumericalError, match="colloid velocity"):
        for _ in range(5):
            fl.step(1)
    assert np.hypot(*fl.colloid()["position"][:2]) <= 3.0 + 1e-12


def test_a_force_that_alone_moves_the_sphere_half_a_box_per_step_is_refused():
    # Regression (fuzzing, CI of 18 Dec): F = 3e15 on a free sphere in a 6³ box sent it 10¹¹ box
    # lengths a step and four steps took minutes. ½ |F|/M Δt² beyond half the shortest period is
    # refused when the colloid is added, and the fluid is left as it was.
    fl = Fluid.periodic_box(P, box=(6, 6, 6), seed=1)
    n0, x0 = fl.particle_count, fl.positions()
    a = 0.9688416757956404
    mass = 4.0 / 3.0 * np.pi * a**3 * P.n * P.m
    limit = 2.0 * 3.0 * mass / P.dt**2
    for force, mode in [((0.0, 0.0, -3110281571671111.0), "free"), ((0.0, 1.01 * limit, 0.0), "free"),
                        ((0.0, 0.0, -1.01 * limit), "constrained")]:
        with pytest.raises(mpcflow.ParameterError, match="colloid force"):
            fl.add_colloid(a, position=(5.78, 0.0, 4.88), mode=mode, force=force)
        assert fl.colloid() is None and fl.particle_count == n0
        assert np.array_equal(fl.positions(), x0)
    # Only what the mode lets move counts: a constrained sphere ignores a radial force.
    fl.add_colloid(a, position=(5.78, 0.0, 4.88), mode="constrained", force=(1.01 * limit, 0.0, 0.0))


@pytest.mark.parametrize("scene", ["box", "channel"])
def test_a_sphere_that_would_travel_half_a_period_in_one_step_stops_with_the_state_intact(scene):
    # Below the force's limit the velocity it builds up is caught at the next step, before anything
    # moves: the refused step leaves fluid, colloid and step count as they were.
    if scene == "box":
        fl = Fluid.periodic_box(P, box=(6, 6, 6), seed=2)
    else:
        fl = Fluid.channel(P, radius=4.0, length=6.0, seed=2, body_force=0.0)
    fl.add_colloid(1.0, position=(0.0, 0.0, 3.0), mode="constrained" if scene == "channel" else "free")
    fl.step(2)
    fl.set_colloid_motion((0.0, 0.0, 31.0))  # |V| Δt = 3.1 > L/2 = 3
    before = (fl.positions(), fl.velocities(), fl.colloid()["position"], fl.steps_done)
    with pytest.raises(mpcflow.NumericalError, match="half the shortest period") as refused:
        fl.step(1)
    # The numbers are finite: the message says the step was refused, not that a value went bad.
    assert str(refused.value).startswith(f"step {before[3]} refused") and "non-finite" not in str(refused.value)
    after = (fl.positions(), fl.velocities(), fl.colloid()["position"], fl.steps_done)
    assert all(np.array_equal(u, v) for u, v in zip(before, after))
    fl.set_colloid_motion((0.0, 0.0, 29.0))  # just inside: runs
    fl.step(1)
    assert fl.steps_done == before[3] + 1


def test_a_radius_too_small_for_a_mass_is_refused():
    fl = Fluid.periodic_box(P, box=(6, 6, 6), seed=1)
    with pytest.raises(mpcflow.ParameterError, match="colloid radius = 1e-110"):
        fl.add_colloid(1e-110, position=(1.0, 1.0, 1.0), mode="free")
    assert fl.colloid() is None


def _channel_in_flow(reynolds, R, L, a, r0, seed, dt=0.1):
    from mpcflow import params as design
    from mpcflow.poiseuille import design_params, parabolic_velocities

    d = design.evaluate_parameters(reynolds, radius=R, lc=1.0, dt=dt, n=10, rule="at+a", length=L)
    fl = Fluid.channel(design_params(d), radius=R, length=L, seed=seed, body_force=d.body_force)
    fl.set_velocities(parabolic_velocities(fl, d.max_velocity))
    fl.add_colloid(a, position=(r0, 0.0, 0.5 * L), mode="free")
    return fl, d


def test_fluid_reflected_by_the_wall_never_ends_inside_the_sphere():
    # Regression (stability matrix, touching-wall): the particles streamed with the sphere were
    # chosen by the closest approach of their straight path, which missed particles that bounce off
    # the wall and come back into the gap (one ended 0.008 inside the sphere at step 39).
    R, a = 6.0, 2.0
    fl, d = _channel_in_flow(10, R, 8.0, a, R - a, seed=6)
    fl.set_colloid_motion((0.2, 0.0, d.max_velocity * (1 - ((R - a) / R) ** 2)))
    for _ in range(80):
        fl.step(1)
        assert nearest_distance(fl) >= a * (1 - 1e-12)
    assert fl.colloid_record()["reach_misses"] == 0


def test_fluid_meets_the_periodic_image_it_moves_towards():
    # Regression (stability matrix, lambda-1): with Δt = 1 (λ = lc) and a sphere of diameter 6 in a
    # period of 8, a particle could pass half a period within a step and meet the next image of the
    # sphere, which was not looked at (one ended 1.1 inside).
    a = 3.0
    fl, d = _channel_in_flow(2, 6.0, 8.0, a, 0.5, seed=10, dt=1.0)
    for _ in range(150):
        fl.step(1)
        assert nearest_distance(fl) >= a * (1 - 1e-12)
    assert fl.colloid_record()["reach_misses"] == 0


def test_same_bits_with_and_without_the_vector_unit(tmp_path):
    """The vector streaming, draws and far-particle filter (AVX-512, AVX2) give the same numbers
    as the scalar code: a channel with a sphere run in subprocesses with MPCFLOW_SIMD=0, 1 and
    unset (the processor's best) ends in the same bits."""
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, numpy as np, mpcflow\n"
        "P = mpcflow.Params(lc=1.0, n=10, dt=0.1)\n"
        "fl = mpcflow.Fluid.channel(P, radius=5.0, length=8.0, seed=4, body_force=1e-3)\n"
        "fl.add_colloid(1.5, position=(1.0, 0.5, 3.0))\n"
        "fl.step(40)\n"
        "h = hashlib.sha256(fl.positions().tobytes() + fl.velocities().tobytes()"
        " + np.asarray(fl.colloid()['velocity']).tobytes()).hexdigest()\n"
        "print(h, mpcflow._core.simd_level())\n"
    )
    out = {}
    for simd in ("0", "1", None):
        env = dict(os.environ)
        env.pop("MPCFLOW_SIMD", None)
        if simd is not None:
            env["MPCFLOW_SIMD"] = simd
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        digest, level = res.stdout.split()
        out[simd] = (digest, int(level))
    assert out["0"][1] == 0
    assert out["1"][1] <= 1
    assert out["0"][0] == out["1"][0] == out[None][0]
