"""Exact restarts: a run resumed from a checkpoint continues bit for bit (issue 7, engine part)."""

import numpy as np
import pytest

import mpcflow
from mpcflow import Fluid, Params


def scene():
    fl = Fluid.channel(Params(lc=1.0, n=10, dt=0.1), radius=5.0, length=6.0, seed=3, body_force=2e-3)
    fl.add_colloid(1.5, position=(1.0, 0.0, 3.0), mode="free")
    return fl


def test_resume_equals_uninterrupted_run(tmp_path):
    a = scene()
    a.step(40)
    b = scene()
    b.step(20)
    path = tmp_path / "state.ckpt"
    b.save_checkpoint(path)
    del b
    c = Fluid.load_checkpoint(path, threads=1)
    c.step(20)
    assert c.steps_done == a.steps_done == 40
    assert np.array_equal(a.positions(), c.positions())
    assert np.array_equal(a.velocities(), c.velocities())
    for key in ("position", "velocity", "omega"):
        assert np.array_equal(a.colloid()[key], c.colloid()[key])
    assert a.checkpoint() == c.checkpoint()


def test_damaged_checkpoint_is_refused_and_old_one_survives(tmp_path):
    fl = scene()
    path = tmp_path / "state.ckpt"
    fl.save_checkpoint(path)
    good = path.read_bytes()
    with pytest.raises(mpcflow.StateError, match="checksum"):
        Fluid.from_checkpoint(good[:-1000])
    with pytest.raises(mpcflow.StateError, match="magic"):
        Fluid.from_checkpoint(b"garbage")
    with pytest.raises(mpcflow.ParameterError, match="bytes"):
        Fluid.from_checkpoint("a string")
    assert Fluid.from_checkpoint(path.read_bytes()).steps_done == 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".ckpt-")]
