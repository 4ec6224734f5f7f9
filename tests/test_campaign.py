"""mpcflow reproduce: a tiny campaign end to end (skip, stop and resume, target-error stopping)."""

import os
import textwrap

import pytest

from mpcflow.campaign import load_campaign, main, plan, read_runs, read_series, run_campaign, series_path
from mpcflow.errors import ParameterError

SCENE = """
name = "tiny"
kind = "constrained"
[fluid]
lc = 1.0
n = 5.0
dt = 0.1
[channel]
radius = 4.0
length = 4.0
[flow]
reynolds = 2.0
viscosity = "formula"
[colloid]
a_over_R = 0.3
r_over_R = 0.2
[run]
steps = {steps}
warmup = 0
sample_every = 20
checkpoint_every_seconds = 0.0
# n = 5 keeps the runs short; it puts Sc below 5, which these mechanics tests may ignore
allow_outside_bounds = true
"""


def _campaign(tmp_path, steps=400, loose=1e9, tight=1e-12, runs=3):
    (tmp_path / "tiny.toml").write_text(SCENE.format(steps=steps))
    text = textwrap.dedent(f"""
        name = "tiny"
        description = "test"
        [defaults]
        runs = {runs}
        min_runs = 2
        [[sweep]]
        name = "loose"
        scene = "tiny.toml"
        [sweep.grid]
        "colloid.r_over_R" = [0.0, 0.2]
        [sweep.target]
        quantity = "lift_force"
        error = {loose}
        [[sweep]]
        name = "tight"
        scene = "tiny.toml"
        [sweep.set]
        "colloid.r_over_R" = 0.3
        [sweep.target]
        quantity = "lift_force"
        error = {tight}
        """)
    path = tmp_path / "camp.toml"
    path.write_text(text)
    return str(path)


def test_campaign_skips_what_results_hold_and_stops_points_at_their_target(tmp_path):
    camp = _campaign(tmp_path)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    rep = run_campaign(camp, out, res, workers=1, log=None)
    assert rep.failed == {} and not rep.stopped
    rows = read_runs(res)
    per_point = {}
    for r in rows:
        per_point.setdefault((r["sweep"], r["label"]), []).append(r["run"])
    # a target that any error meets: the points stop at min_runs; one no error meets: all runs
    assert sorted(per_point[("loose", "r_over_R=0")]) == [0, 1]
    assert sorted(per_point[("loose", "r_over_R=0.2")]) == [0, 1]
    assert sorted(per_point[("tight", "base")]) == [0, 1, 2]
    # coverage before precision: every point's first run, then every point's second, then the
    # extra run of the point that has not reached its target
    order = [(r["sweep"], r["label"], r["run"]) for r in sorted(rows, key=lambda r: r["recorded"])]
    assert [run for *_, run in order] == [0, 0, 0, 1, 1, 1, 2]
    assert order[-1] == ("tight", "base", 2)
    assert rep.finished_points == rep.total_points == 3
    for r in rows:
        assert r["cpu_seconds"] > 0 and r["samples"] == 20 and r["kind"] == "constrained"
        assert r["scene.colloid.a_over_R"] == 0.3
        s = read_series(series_path(res, r["sweep"], r["label"], r["run"]))
        assert s["lift_force"].size == 20
    # a second call runs nothing, even with the scratch folder gone (the results decide)
    import shutil

    shutil.rmtree(out)
    rep2 = run_campaign(camp, out, res, workers=1, log=None)
    assert rep2.ran == [] and read_runs(res) == rows


def test_campaign_stopped_by_its_time_limit_resumes_to_the_same_numbers(tmp_path):
    camp = _campaign(tmp_path, steps=4000, runs=2, loose=1e9, tight=1e9)
    # the reference in a folder of its own: a sibling's measured rate would keep the 0.2 s
    # campaign below from starting a run at all (checked at the end)
    ref_out, ref_res = str(tmp_path / "ref" / "scratch"), str(tmp_path / "ref" / "results")
    run_campaign(camp, ref_out, ref_res, workers=1, log=None, only=["tight"])
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    rep = run_campaign(camp, out, res, workers=1, log=None, only=["tight"], max_seconds=0.2)
    assert rep.stopped and read_runs(res) == []
    assert os.path.isdir(os.path.join(out, "tight", "runs", "base__run000.h5.checkpoint"))
    rep = run_campaign(camp, out, res, workers=1, log=None, only=["tight"])
    assert not rep.stopped and len(rep.ran) == 2
    key = lambda rows: sorted((r["run"], r["lift_force"], r["axial_velocity"], r["seed"]) for r in rows)  # noqa: E731
    assert key(read_runs(res)) == key(read_runs(ref_res))
    # a fresh run predicted (from a sibling results folder's rate) not to finish in time is not
    # started: nothing would survive of it if the scratch folder goes
    out2, res2 = str(tmp_path / "ref" / "scratch2"), str(tmp_path / "ref" / "results2")
    rep = run_campaign(camp, out2, res2, workers=1, log=None, only=["tight"], max_seconds=0.2)
    assert rep.stopped and rep.ran == [] and read_runs(res2) == []
    assert not os.path.isdir(os.path.join(out2, "tight", "runs", "base__run000.h5.checkpoint"))


def test_reproduce_command_exit_codes_and_plan(tmp_path, capsys):
    camp = _campaign(tmp_path, steps=4000, runs=2)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    assert main([camp, "--out", out, "--results", res, "--workers", "1", "--only", "tight",
                 "--max-hours", str(0.2 / 3600)]) == 3
    assert main([camp, "--out", out, "--results", res, "--plan"]) == 0
    text = capsys.readouterr().out
    assert "tight" in text and "0/2 runs open" in text
    assert main([camp, "--only", "nonesuch", "--out", out, "--results", res]) == 2
    assert "has no sweep 'nonesuch'" in capsys.readouterr().err


def test_only_one_point_of_a_sweep_runs_that_point_alone(tmp_path, capsys):
    # --only SWEEP:LABEL (the label as --plan prints it): the one point the report says would tell
    camp = _campaign(tmp_path)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    rep = run_campaign(camp, out, res, workers=1, log=None, only=["loose:r_over_R=0.2"])
    assert rep.failed == {} and rep.total_points == 1
    assert sorted((r["sweep"], r["label"]) for r in read_runs(res)) == [("loose", "r_over_R=0.2")] * 2
    assert main([camp, "--out", out, "--results", res, "--only", "loose:r_over_R=0.5"]) == 2
    err = capsys.readouterr().err
    assert "only = 'loose:r_over_R=0.5'" in err and "r_over_R=0, r_over_R=0.2" in err


def test_only_takes_several_entries_after_one_flag_or_repeated(tmp_path, capsys):
    camp = _campaign(tmp_path)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    for argv in (["--only", "tight", "loose:r_over_R=0.2"], ["--only", "tight", "--only", "loose:r_over_R=0.2"]):
        assert main([camp, "--out", out, "--results", res, "--plan"] + argv) == 0
        text = capsys.readouterr().out
        assert "tight" in text and "r_over_R=0.2" in text and "r_over_R=0 " not in text


def test_campaign_file_errors_name_the_key(tmp_path):
    (tmp_path / "tiny.toml").write_text(SCENE.format(steps=400))
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[[sweep]]\nname = "a"\nscene = "tiny.toml"\nruns = 0\n')
    with pytest.raises(ParameterError, match=r"sweep 'a' runs = 0: an integer >= 1"):
        load_campaign(str(bad))
    bad.write_text('name = "x"\n[[sweep]]\nname = "a"\nscene = "tiny.toml"\n[sweep.grid]\n'
                   '"colloid.a_over_R" = [2.0]\n')
    with pytest.raises(ParameterError, match=r"colloid.a_over_R = 2.0"):
        load_campaign(str(bad))


def test_free_and_poiseuille_runs_are_recorded_and_reported(tmp_path):
    """The kinds the reduced campaign runs besides the held sphere: each free run's row has r_max, b and
    ⟨r⟩/R, its series r, φ and v_z; a Poiseuille row its fit; and the reproduction report reads them."""
    from mpcflow.reproduction import make_reproduction

    free = SCENE.format(steps=600).replace('kind = "constrained"', 'kind = "free"')
    (tmp_path / "free.toml").write_text(free)
    pois = "\n".join(line for line in SCENE.format(steps=600).splitlines()
                     if not line.startswith(("a_over_R", "r_over_R", "[colloid]")))
    (tmp_path / "pois.toml").write_text(pois.replace('kind = "constrained"', 'kind = "poiseuille"'))
    (tmp_path / "camp.toml").write_text(textwrap.dedent("""
        name = "kinds"
        description = "test"
        [[sweep]]
        name = "free"
        scene = "free.toml"
        runs = 2
        [[sweep]]
        name = "flow"
        scene = "pois.toml"
        runs = 2
        """))
    res = str(tmp_path / "results")
    rep = run_campaign(str(tmp_path / "camp.toml"), str(tmp_path / "scratch"), res, workers=1, log=None)
    assert rep.failed == {}
    rows = read_runs(res)
    kinds = sorted(r["kind"] for r in rows)
    assert kinds == ["free", "free", "poiseuille", "poiseuille"]
    for r in rows:
        s = read_series(series_path(res, r["sweep"], r["label"], r["run"]))
        if r["kind"] == "free":
            # b may have no half-maximum inside [0, R − a] in a run this short: NaN, not a number made up
            assert 0 < r["r_max"] < 4.0 * 0.7 + 1e-9 and not r["b"] <= 0 and 0 < r["mean_r_over_R"] < 0.7
            assert set(s) >= {"step", "r", "phi", "v_z"} and s["r"].size == r["samples"]
            assert s["r"].max() <= 4.0 * 0.7 + 1e-9
        else:
            assert r["fit.max_velocity"] > 0 and "fit.slip_fraction" in r
            assert set(s) >= {"r_inner", "r_outer", "velocity", "velocity_error"}
    text = open(make_reproduction([res], str(tmp_path / "docs")), encoding="utf-8").read()
    assert "## Fig. 2" in text and "slip u(R)/u_max" in text


def test_shipped_reduced_campaign_loads_and_plans(tmp_path):
    c = load_campaign("reduced")
    states = plan(c, str(tmp_path / "o"), str(tmp_path / "r"))
    assert len(states) >= 10
    names = {s.spec.name for s in states}
    assert {"poiseuille-re20", "lift-re20-a0.3-mg", "lift-re20-a0.3"} <= names
    assert load_campaign(c.source).to_toml() == c.to_toml()
    # sweeps of one priority share out their points in turn: the two a/R = 0.3 curves side by side
    order = [(s.spec.name, s.label) for s in states]
    assert order[0][0] == "poiseuille-re20"
    assert order[1:5] == [("lift-re20-a0.3-mg", "r_over_R=0.3"), ("lift-re20-a0.3", "r_over_R=0.3"),
                          ("lift-re20-a0.3-mg", "r_over_R=0.5"), ("lift-re20-a0.3", "r_over_R=0.5")]


@pytest.mark.parametrize("signame,code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_stops_the_campaign_cleanly_and_the_next_call_resumes(tmp_path, signame, code):
    import signal
    import subprocess
    import sys
    import time

    camp = _campaign(tmp_path, steps=6000, runs=2, tight=1e9)
    text = (tmp_path / "tiny.toml").read_text().replace("checkpoint_every_seconds = 0.0",
                                                         "checkpoint_every_steps = 200")
    (tmp_path / "tiny.toml").write_text(text)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    cmd = [sys.executable, "-m", "mpcflow.cli", "reproduce", camp, "--out", out, "--results", res,
           "--only", "tight", "--workers", "2", "--threads", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ckpt = os.path.join(out, "tight", "runs", "base__run000.h5.checkpoint", "fluid.ckpt")
    t0 = time.time()
    while not os.path.exists(ckpt) and time.time() - t0 < 60:
        time.sleep(0.1)
    proc.send_signal(getattr(signal, signame))
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "stopped by signal" in stderr
    assert read_runs(res) == []
    # the interrupted run keeps its checkpoint for the next call to resume from
    assert os.path.exists(ckpt)
    rep = run_campaign(camp, out, res, workers=1, log=None, only=["tight"])
    assert len(rep.ran) == 2 and not rep.stopped


def test_campaign_on_a_dask_cluster_records_the_same_numbers_as_the_local_pool(tmp_path):
    distributed = pytest.importorskip("dask.distributed", reason="dask[distributed] is not installed "
                                      "(pip install \"mpcflow[dask]\")")
    camp = _campaign(tmp_path)
    run_campaign(camp, str(tmp_path / "o1"), str(tmp_path / "r1"), workers=1, log=None, only=["loose"])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        rep = run_campaign(camp, str(tmp_path / "o2"), str(tmp_path / "r2"), dask=client, threads=1,
                           log=None, only=["loose"])
    assert rep.failed == {} and len(rep.ran) == 4
    key = lambda rows: sorted((r["label"], r["run"], r["seed"], r["lift_force"], r["axial_velocity"])  # noqa: E731
                              for r in rows)
    assert key(read_runs(str(tmp_path / "r2"))) == key(read_runs(str(tmp_path / "r1")))


def test_with_a_time_limit_a_run_predicted_not_to_fit_is_not_started(tmp_path):
    camp = _campaign(tmp_path, steps=4000, runs=2)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    run_campaign(camp, out, res, workers=1, log=None, only=["loose"])     # measures the rate
    rep = run_campaign(camp, out, res, workers=1, log=None, only=["tight"], max_seconds=0.02)
    assert rep.ran == [] and rep.stopped
    assert not os.path.exists(os.path.join(out, "tight", "runs", "base__run000.h5"))


def test_a_signal_stops_the_whole_campaign(tmp_path):
    """SIGTERM during a run of a one-worker campaign (the run happens in the campaign's own
    process) stops the campaign with 128 + 15, records nothing half-done and starts no further
    run (it used to be reported as one failed run, and the campaign went on with the next)."""
    import signal
    import subprocess
    import sys
    import time

    camp = _campaign(tmp_path, steps=400000, runs=2, loose=1e9, tight=1e9)
    out, res = str(tmp_path / "scratch"), str(tmp_path / "results")
    proc = subprocess.Popen([sys.executable, "-m", "mpcflow.cli", "reproduce", camp, "--out", out,
                             "--results", res, "--workers", "1", "--only", "tight"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = os.path.join(out, "tight", "runs", "base__run000.h5")
    deadline = time.time() + 120
    while not os.path.isfile(first):
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.time() < deadline
        time.sleep(0.02)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    text = stdout.decode() + stderr.decode()
    assert proc.returncode == 128 + signal.SIGTERM, text
    assert "FAILED" not in text and "Traceback" not in text
    assert "run 1: started" not in text and "stopped by signal 15" in text
    assert read_runs(res) == []


def test_cpu_hours_of_a_row_count_the_calibration_in_cpu_seconds():
    from mpcflow.campaign import row_cpu_hours

    # a row that kept the calibration's CPU time adds it
    row = {"cpu_seconds": 7000.0, "wall_seconds": 4000.0, "calibration_seconds": 30.0,
           "calibration_cpu_seconds": 56.0}
    assert row_cpu_hours(row) == pytest.approx((7000.0 + 56.0) / 3600.0, rel=1e-15)
    # one recorded before that: the calibration's wall time at the run's own CPU per wall second
    del row["calibration_cpu_seconds"]
    assert row_cpu_hours(row) == pytest.approx((7000.0 + 30.0 * 7000.0 / 4000.0) / 3600.0, rel=1e-15)
    row["calibration_cpu_seconds"] = ""   # as read back from a CSV where the column came later
    assert row_cpu_hours(row) == pytest.approx((7000.0 + 52.5) / 3600.0, rel=1e-15)
    # no calibration (reused, or the formula ν): the run alone
    assert row_cpu_hours({"cpu_seconds": 3600.0, "wall_seconds": 2000.0, "calibration_seconds": 0.0,
                          "calibration_cpu_seconds": 0.0}) == 1.0
