"""Sweeps: derived seeds, process pool, skip on re-run, resume of an unfinished run, Dask = pool,
merge (mean, error of the mean, eq. 11 spread, CPU time), CLI and bad input."""

import json
import math
import os
import warnings

import h5py
import numpy as np
import pytest

from mpcflow.errors import ParameterError, StateError
from mpcflow.run import load_run, run_scene
from mpcflow.scene import Scene
from mpcflow.sweep import (Sweep, derive_seed, load_summary, main, merge_sweep, parse_set, run_sweep)


def tiny_constrained(**run):
    d = {"name": "tiny-lift", "kind": "constrained",
         "channel": {"radius": 4.0, "length": 4.0}, "flow": {"reynolds": 2.0},
         "colloid": {"a_over_R": 0.3, "r_over_R": 0.2},
         "run": {"seed": 5, "steps": 800, "warmup": 20, "sample_every": 50, **run}}
    return Scene.from_dict(d)


GRID = {"colloid.r_over_R": [0.0, 0.4]}


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    sw = Sweep(tiny_constrained(), GRID, runs=2, out=out)
    rep = run_sweep(sw, workers=2, threads=1, merge=True)
    return sw, rep


def test_seed_derivation_is_documented_hash():
    import hashlib

    s = derive_seed(5, 1, {"colloid.r_over_R": 0.4})
    text = '{}|5|1|{{"colloid.r_over_R":0.4}}'.format("mpcflow.sweep.seed/v1")
    assert s == int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big")
    assert 0 <= s < 2**64
    assert s != derive_seed(5, 0, {"colloid.r_over_R": 0.4}) != derive_seed(6, 1, {"colloid.r_over_R": 0.4})
    # seeds use resolved values: 10 and 10.0 give the same runs
    base = tiny_constrained()
    a = Sweep(base, {"flow.reynolds": [2]}, runs=1, out="x").tasks[0].seed
    b = Sweep(base, {"flow.reynolds": [2.0]}, runs=1, out="x").tasks[0].seed
    assert a == b


def test_pool_sweep_files_and_seeds(pool_sweep):
    sw, rep = pool_sweep
    assert len(sw.tasks) == 4 and sorted(rep.ran) == sorted(t.path for t in sw.tasks) and not rep.failed
    names = sorted(os.listdir(os.path.join(sw.out, "runs")))
    assert [n for n in names if n.endswith(".h5")] == ["r_over_R=0.4__run000.h5", "r_over_R=0.4__run001.h5",
                                                        "r_over_R=0__run000.h5", "r_over_R=0__run001.h5"]
    seeds = set()
    for t in sw.tasks:
        d = load_run(t.path)
        assert d.complete and d.attrs["seed"] == t.seed == d.scene.run.seed
        assert d.scene.colloid.r_over_R == t.point["colloid.r_over_R"]
        seeds.add(t.seed)
    assert len(seeds) == 4
    manifest = json.load(open(os.path.join(sw.out, "sweep.json")))
    assert manifest["runs"] == 2 and len(manifest["tasks"]) == 4


def test_rerun_skips_finished_and_resumes_unfinished(pool_sweep, tmp_path):
    sw, _ = pool_sweep
    before = {t.path: os.path.getmtime(t.path) for t in sw.tasks}
    rep = run_sweep(Sweep(tiny_constrained(), GRID, runs=2, out=sw.out), workers=2)
    assert sorted(rep.skipped) == sorted(before) and not rep.ran
    assert {p: os.path.getmtime(p) for p in before} == before
    # an unfinished run (stopped half way, with a checkpoint) is resumed and then equals the pool's file
    sw2 = Sweep(tiny_constrained(checkpoint_every_steps=100), {"colloid.r_over_R": [0.0]}, runs=1, out=tmp_path)
    task = sw2.tasks[0]
    os.makedirs(os.path.dirname(task.path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        part = run_scene(task.scene, out=task.path, stop_after_steps=420, progress=False)
    assert part.status == "stopped"
    rep = run_sweep(sw2, workers=1)
    assert rep.ran == [task.path]
    d = load_run(task.path)
    assert d.complete and d.attrs["resumes"] == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        whole = run_scene(task.scene, out=str(tmp_path / "whole.h5"), progress=False)
    np.testing.assert_array_equal(d.samples["lift_force"], load_run(whole.path).samples["lift_force"])


def test_merge_mean_error_spread(pool_sweep):
    sw, rep = pool_sweep
    s = load_summary(rep.summary_path)
    assert sorted(s) == ["r_over_R=0", "r_over_R=0.4"]
    for label, g in s.items():
        files = [t.path for t in sw.tasks if t.label == label]
        vals = np.array([load_run(f).results_attrs["lift_force_scaled"] for f in files])
        cpu = sum(load_run(f).attrs["cpu_seconds"] for f in files)
        assert g["n_runs"] == 2
        np.testing.assert_allclose(g["runs"]["lift_force_scaled"], vals)
        assert g["lift_force_scaled"] == pytest.approx(vals.mean())
        assert g["lift_force_scaled_spread"] == pytest.approx(vals.std(ddof=1))
        assert g["lift_force_scaled_error"] == pytest.approx(vals.std(ddof=1) / math.sqrt(2))
        assert g["cpu_seconds"] == pytest.approx(cpu) and cpu > 0
        assert math.isfinite(g["axial_velocity_ratio"])


def test_merge_with_discard_uses_the_kept_samples(tmp_path, capsys):
    from mpcflow.sweep import merge_runs

    # 32 samples per run (the pool's runs have 16, the least a run may keep)
    sw = Sweep(tiny_constrained(sample_every=25), GRID, runs=2, out=tmp_path / "sw")
    run_sweep(sw, workers=1, threads=1)
    files = [t.path for t in sw.tasks]
    out = merge_runs(files, str(tmp_path / "summary.h5"), discard="50%")
    s = load_summary(out)
    for label, g in s.items():
        runs = [load_run(t.path) for t in sw.tasks if t.label == label]
        n = runs[0].samples["lift_force"].size
        kept = np.array([d.samples["lift_force"][n // 2:].mean() for d in runs])
        np.testing.assert_allclose(g["runs"]["lift_force"], kept, rtol=1e-12)
        assert g["lift_force"] == pytest.approx(kept.mean(), rel=1e-12)
        assert n == 32 and g["discarded_samples"] == 2 * (n // 2)
    with h5py.File(out) as f:
        assert "50%" in f.attrs["discard"]
    assert main(["--merge-only", str(sw.out), "--discard", "half"]) == 2
    assert "--discard" in capsys.readouterr().err
    assert main([str(tmp_path / "x.toml"), "--out", str(tmp_path / "o"), "--discard", "10%"]) == 2
    assert "applies to the merge" in capsys.readouterr().err


def test_dask_local_cluster_equals_pool(pool_sweep, tmp_path):
    distributed = pytest.importorskip("dask.distributed", reason="dask[distributed] is not installed "
                                      "(pip install \"mpcflow[dask]\")")
    sw, _ = pool_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        rep = run_sweep(Sweep(tiny_constrained(), GRID, runs=2, out=tmp_path), dask=client, threads=1)
    assert len(rep.ran) == 4 and not rep.failed
    for t in sw.tasks:
        other = os.path.join(tmp_path, os.path.relpath(t.path, sw.out))
        a, b = load_run(t.path), load_run(other)
        assert a.attrs["seed"] == b.attrs["seed"]
        for k in a.samples:
            np.testing.assert_array_equal(a.samples[k], b.samples[k], err_msg=k)
        assert a.results_attrs["lift_force"] == b.results_attrs["lift_force"]


def test_dask_missing_is_a_clear_error(monkeypatch, tmp_path):
    import builtins

    real = builtins.__import__

    def fake(name, *a, **k):
        if name.startswith("dask"):
            raise ImportError("no dask")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(ParameterError, match=r"mpcflow\[dask\]"):
        run_sweep(Sweep(tiny_constrained(), GRID, runs=1, out=tmp_path), dask="tcp://127.0.0.1:1")


def test_bad_input_names_the_option(tmp_path):
    with pytest.raises(ParameterError, match="colloid.r_over_R"):
        Sweep(tiny_constrained(), {"colloid.r_over_R": [0.0, 0.9]}, out=tmp_path)  # > 1 - a/R
    with pytest.raises(ParameterError, match="unknown scene key colloid.radius"):
        Sweep(tiny_constrained(), {"colloid.radius": [1.0]}, out=tmp_path)
    with pytest.raises(ParameterError, match="run.seed"):
        Sweep(tiny_constrained(), {"run.seed": [1, 2]}, out=tmp_path)
    with pytest.raises(ParameterError, match="runs"):
        Sweep(tiny_constrained(), GRID, runs=0, out=tmp_path)
    with pytest.raises(ParameterError, match="empty"):
        Sweep(tiny_constrained(), {"flow.reynolds": []}, out=tmp_path)
    with pytest.raises(ParameterError, match="--set"):
        parse_set(["flow.reynolds"])
    with pytest.raises(ParameterError, match="workers"):
        run_sweep(Sweep(tiny_constrained(), GRID, out=tmp_path), workers=0)
    assert parse_set(["flow.reynolds=1,10", 'fluid.rule="at-a"']) == {"flow.reynolds": [1, 10],
                                                                       "fluid.rule": ["at-a"]}


def test_other_base_scene_in_same_folder_is_refused(pool_sweep):
    sw, _ = pool_sweep
    with pytest.raises(StateError, match="another base scene"):
        run_sweep(Sweep(tiny_constrained(steps=1600), GRID, out=sw.out))


def test_cli(pool_sweep, tmp_path, capsys):
    sw, _ = pool_sweep
    toml = tmp_path / "tiny.toml"
    toml.write_text(tiny_constrained().to_toml())
    assert main([str(toml), "--set", "colloid.r_over_R=0,0.4", "--runs", "2", "--out", sw.out, "--merge"]) == 0
    out = capsys.readouterr().out
    assert "0 ran, 4 skipped" in out and "summary.h5" in out
    assert main([str(toml), "--set", "colloid.r_over_R=0,1.5", "--out", str(tmp_path / "x")]) == 2
    assert "colloid.r_over_R" in capsys.readouterr().err
    assert main([str(toml), "--runs", "2"]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["--merge-only", str(tmp_path / "nope")]) == 2
    from mpcflow.cli import main as cli_main

    assert cli_main(["sweep", "--merge-only", sw.out]) == 0
    with h5py.File(os.path.join(sw.out, "summary.h5"), "r") as f:
        assert f.attrs["format"] == "mpcflow.sweep_summary" and f.attrs["n_points"] == 2


def test_merge_empty_folder_is_an_error(tmp_path):
    with pytest.raises(StateError, match="no complete"):
        merge_sweep(tmp_path)


def test_single_run_error_of_r_max_and_b_by_block_bootstrap():
    """One free run has no spread over runs; its r_max and b errors come from a block bootstrap of its own
    correlated series (AR(1), phi = 0.9, 2 tau_int ~ 19 samples). They must match the true run-to-run
    spread of r_max and b (from 80 independent series at the same fixed bandwidth) -- an iid bootstrap
    would be about sqrt(19) ~ 4 times too small -- and a run spanning too few correlation times gets none."""
    from types import SimpleNamespace

    from scipy import signal

    from mpcflow import kde
    from mpcflow.sweep import free_peak_bootstrap

    def series(rng, n, phi):
        eps = rng.normal(size=n) * math.sqrt(1 - phi * phi)
        x = signal.lfilter([1.0], [1.0, -phi], eps, zi=[phi * rng.normal()])[0]
        return np.clip(0.45 + 0.06 * x, 1e-3, 0.7)

    def run(r):
        return SimpleNamespace(scene=SimpleNamespace(channel=SimpleNamespace(radius=1.0),
                                                     colloid=SimpleNamespace(a_over_R=0.3)), samples={"r": r})

    rng = np.random.default_rng(1)
    n, phi = 1000, 0.9
    est = [free_peak_bootstrap(run(series(rng, n, phi))) for _ in range(6)]
    assert all(e["reason"] == "" and e["blocks"] >= 8 for e in est)
    h = kde.radial_kde(series(rng, n, phi), 0.7).bandwidth
    truth = []
    for _ in range(80):
        P = kde.radial_kde(series(rng, n, phi), 0.7, bandwidth=h)
        s = kde.peak_features(P.r, P.P)
        truth.append((s.r_max, s.b))
    true_err = np.std(truth, axis=0, ddof=1)
    for j, name in enumerate(("r_max_error", "b_error")):
        ratio = np.mean([e[name] for e in est]) / true_err[j]
        assert 0.65 < ratio < 1.5, (name, ratio)
    short = free_peak_bootstrap(run(series(rng, 200, 0.995)))
    assert math.isnan(short["r_max_error"]) and "correlation times" in short["reason"]
