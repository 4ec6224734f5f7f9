"""The command line (issue 32): conventions, refusals of what the method cannot do well, bad input,
and SIGINT/SIGTERM stopping a run like --max-seconds (tested with real signals to a real process)."""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from mpcflow import __version__, cli
from mpcflow.run import checkpoint_dir, load_run, run_scene
from mpcflow.scene import Scene


def small_scene(**run):
    """About 4600 particles; 1600 sampled steps take about two seconds."""
    return Scene.from_dict({
        "name": "sig", "kind": "free", "fluid": {"lc": 1.0},
        "channel": {"radius": 5.0, "length": 6.0}, "flow": {"reynolds": 5.0},
        "colloid": {"a_over_R": 0.3, "r_over_R": 0.3},
        "run": {"seed": 11, "steps": 1600, "warmup": 100, "sample_every": 20, "checkpoint_every_steps": 100,
                **run},
        "output": {"chunk_samples": 4}})


def write_scene(tmp_path, scene):
    path = tmp_path / f"{scene.name}.toml"
    path.write_text(scene.to_toml())
    return path


def test_version_and_bare_command_print_and_exit_0(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"mpcflow {__version__}"
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: mpcflow") and "run" in out and "reproduce" in out


@pytest.mark.parametrize("command", ["run", "params", "scenes"])
def test_an_unknown_option_prints_the_usage_of_its_subcommand(command, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([command, "--no-such-option"])
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert f"usage: mpcflow {command}" in err and "unrecognized arguments: --no-such-option" in err


def test_every_option_has_help_text():
    parser, subs = cli._parser()
    for name, sub in subs.items():
        for action in sub._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"mpcflow {name} {action.option_strings[0]} has no help"
                if action.choices:
                    assert all(str(c) in action.help for c in action.choices), action.option_strings


@pytest.mark.parametrize("steps", ["0", "3", "-5"])
def test_too_few_steps_are_refused_not_rounded_up(steps, tmp_path, capsys):
    out = tmp_path / "box.h5"
    assert cli.main(["run", "box", "--steps", steps, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "run.steps" in err and f"--steps {steps}" in err
    assert not out.exists()


def test_resume_with_nothing_to_resume_names_the_path(tmp_path, capsys):
    out = tmp_path / "typo.h5"
    assert cli.main(["run", "tour", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "nothing to resume" in err
    assert not out.exists()


def test_errors_name_the_option_the_value_came_from(tmp_path, capsys):
    out = str(tmp_path / "x.h5")
    assert cli.main(["run", "quick-free", "--set", "colloid.a_over_R=2", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "(given as --set colloid.a_over_R=2)" in err and "site-packages" not in err
    assert cli.main(["run", "quick-free", "--a", "2", "--out", out]) == 2
    assert "(given as --a 2)" in capsys.readouterr().err
    assert cli.main(["run", "quick-free", "--set", "colloid.size=2", "--out", out]) == 2
    assert "unknown scene key colloid.size (given as --set colloid.size=2)" in capsys.readouterr().err


def test_a_run_outside_the_bounds_is_refused_before_any_computation(tmp_path, capsys):
    out = tmp_path / "ma.h5"
    t0 = time.perf_counter()
    assert cli.main(["run", "quick-poiseuille", "--set", "flow.reynolds=1000", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 5 and not out.exists()
    assert "outside the method's bounds" in err and "Ma = " in err and "valid for Re <" in err
    assert "--allow-outside-bounds" in err
    # the same with the shortcut option, and for a scene that calibrates its viscosity
    assert cli.main(["run", "reduced12-poiseuille", "--re", "1000", "--out", str(out)]) == 2
    assert "Ma = " in capsys.readouterr().err and not out.exists()


def test_allowed_outside_the_bounds_warns_in_one_line_and_records_it(tmp_path, capsys):
    path = write_scene(tmp_path, small_scene(steps=200, warmup=0))
    out = tmp_path / "allowed.h5"
    assert cli.main(["run", str(path), "--re", "30", "--allow-outside-bounds", "--out", str(out),
                     "--quiet"]) == 0
    err = capsys.readouterr().err
    warning = [line for line in err.splitlines() if "outside the method's bounds" in line]
    assert len(warning) == 1 and warning[0].startswith("mpcflow: warning: ") and ".py" not in err
    data = load_run(out)
    assert "Ma = " in data.attrs["outside_bounds"] and data.scene.run.allow_outside_bounds


def test_the_api_refuses_outside_the_bounds_unless_the_scene_allows_it(tmp_path):
    from mpcflow.errors import OutsideBoundsWarning, ParameterError

    scene = small_scene(steps=200, warmup=0).with_overrides({"flow.reynolds": 30.0})
    with pytest.raises(ParameterError, match="Ma = .* is not below 0.3"):
        run_scene(scene, out=tmp_path / "a.h5", progress=False)
    with pytest.warns(OutsideBoundsWarning, match="Ma = "):
        run_scene(scene.with_overrides({"run.allow_outside_bounds": True}), out=tmp_path / "b.h5", progress=False)
    # the key is left out of the scene text at its default, so scenes written before it keep their text
    assert "allow_outside_bounds" not in small_scene().to_toml()


def test_more_threads_than_cores_gives_one_line_of_warning(tmp_path, capsys):
    path = write_scene(tmp_path, small_scene(steps=200, warmup=0))
    cores = cli._available_cores()
    assert cli.main(["run", str(path), "--threads", str(cores + 3), "--out", str(tmp_path / "t.h5"),
                     "--quiet"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "--threads" in line]
    assert len(err) == 1 and f"more than the {cores} cores" in err[0]
    assert cli.main(["run", str(path), "--threads", "0", "--out", str(tmp_path / "u.h5")]) == 2
    assert "--threads 0" in capsys.readouterr().err


def test_params_echoes_its_inputs_and_explains_its_outputs(capsys):
    assert cli.main(["params", "--lc", "1.25", "--dt", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "lc = 1.25" in out and "n = 10" in out and "dt = 0.1" in out
    for word in ("kinematic viscosity", "self-diffusion", "Sc = nu/D", "speed of sound", "mean free path",
                 "mass density", "occupation factors"):
        assert word in out, word
    parser, subs = cli._parser()
    assert subs["params"].parse_args([]).lc == 1.0 == Scene.from_dict(
        {"name": "x", "kind": "box", "box": {"size": [4, 4, 4]}}).fluid.lc


def test_builtin_names_run_shipped_scenes_and_write_the_report_format(tmp_path, capsys):
    out = tmp_path / "box.h5"
    assert cli.main(["run", "box", "--steps", "40", "--box", "4", "4", "4", "--out", str(out), "--quiet"]) == 0
    data = load_run(out)
    assert data.complete and data.scene.name == "quick-box" and data.scene.box.size == (4.0, 4.0, 4.0)
    assert f"mpcflow report {out}" in capsys.readouterr().out
    assert cli.main(["report", str(out), "--out", str(tmp_path / "rep")]) == 0


# ----------------------------------------------------------------------------------------------
# real signals


def _start(tmp_path, name):
    path = write_scene(tmp_path, small_scene())
    out = tmp_path / f"{name}.h5"
    proc = subprocess.Popen([sys.executable, "-m", "mpcflow.cli", "run", str(path), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return proc, path, out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("reference") / "whole.h5"
    run_scene(small_scene(), out=path, progress=False)
    return path


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_run_with_a_checkpoint_and_it_resumes_bit_for_bit(sig, tmp_path, reference):
    proc, path, out = _start(tmp_path, sig.name)
    deadline = time.time() + 60
    while not os.path.exists(os.path.join(checkpoint_dir(out), "fluid.ckpt")):
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.time() < deadline
        time.sleep(0.01)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    stdout, stderr = stdout.decode(), stderr.decode()
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr and "signal received" in stderr
    assert f"interrupted by {sig.name}" in stdout and "--resume" in stdout
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted"
        assert f.attrs["checkpoint_step"] == f.attrs["steps_done"]
    assert cli.main(["run", str(path), "--out", str(out), "--resume", "--quiet"]) == 0
    a, b = load_run(reference), load_run(out)
    assert b.complete and b.attrs["resumes"] == 1
    for k in a.samples:
        assert np.array_equal(a.samples[k], b.samples[k]), k


def test_a_sweep_outside_the_bounds_runs_only_when_allowed(tmp_path, capsys):
    path = write_scene(tmp_path, small_scene(steps=200, warmup=0).with_overrides({"flow.reynolds": 30.0}))
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "refused"), "--workers", "1", "--quiet"]) == 1
    assert "outside the method's bounds" in capsys.readouterr().err
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "allowed"), "--workers", "1", "--quiet",
                     "--allow-outside-bounds"]) == 0
