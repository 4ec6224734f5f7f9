"""Scenes as data (issue 7): TOML <-> Scene round trip, the shipped scenes, and bad input named by
its TOML path before anything is computed."""

import doctest
import os
import warnings

import pytest

import mpcflow
import mpcflow.scene
from mpcflow import cli
from mpcflow.scene import (PAPER_A_OVER_R, PAPER_REYNOLDS, SCENE_DIR, Scene, load_scene, scene_names,
                           shipped_scene)

MINIMAL = """
name = "lift"
kind = "constrained"

[channel]
radius = 5.0

[flow]
reynolds = 10

[colloid]
a_over_R = 0.3
r_over_R = 0.4
"""


def minimal_dict():
    return {"name": "lift", "kind": "constrained", "channel": {"radius": 5.0}, "flow": {"reynolds": 10.0},
            "colloid": {"a_over_R": 0.3, "r_over_R": 0.4}, "run": {"steps": 2000, "sample_every": 100}}


def test_minimal_toml_fills_defaults_and_round_trips():
    s = Scene.from_toml(MINIMAL)
    assert s.channel.length == 50.0 and s.channel.bounce == "exact" and s.channel.ghosts is True
    assert s.fluid == mpcflow.scene.FluidSpec(lc=1.0, n=10.0, dt=0.1, rule="at+a")
    assert s.flow.reynolds == 10.0 and isinstance(s.flow.reynolds, float) and s.flow.viscosity == "formula"
    assert s.colloid.mode == "constrained"
    assert (s.run.steps, s.run.sample_every, s.run.warmup) == (50000, 100, "auto")
    assert s.box is None and s.output.profile_bins is None
    text = s.to_toml()
    again = Scene.from_toml(text)
    assert again == s and again.to_toml() == text
    assert Scene.from_dict(s.to_dict()) == s
    assert s.flat()["colloid.a_over_R"] == 0.3


def test_every_shipped_scene_loads_and_round_trips():
    names = scene_names()
    assert {"quick-box", "quick-poiseuille", "quick-constrained", "quick-free"} <= set(names)
    for name in names:
        s = load_scene(name)
        assert s.name == name
        assert Scene.from_toml(s.to_toml()) == s


def test_paper_grid_is_complete_and_follows_table_1():
    names = set(scene_names())
    for re_ in PAPER_REYNOLDS:
        assert f"paper-poiseuille-re{re_:g}" in names
        for a in PAPER_A_OVER_R:
            for kind in ("free", "constrained"):
                assert f"paper-{kind}-re{re_:g}-a{a:g}" in names
                assert f"reduced-{kind}-re{re_:g}-a{a:g}" in names
    s = shipped_scene("paper-free-re30-a0.2")
    assert (s.channel.radius, s.channel.length, s.fluid.lc, s.fluid.n, s.fluid.dt) == (25.0, 250.0, 1.25, 10.0, 0.1)
    assert s.flow.viscosity == "calibrate" and s.run.sample_every == 1000
    assert shipped_scene("paper-constrained-re40-a0.5").fluid.lc == 1.0
    # the paper's parameters are admissible (Ma < 0.3, Sc > 5) with the formula viscosity
    for re_ in PAPER_REYNOLDS:
        s = shipped_scene(f"paper-poiseuille-re{re_:g}")
        assert s.design(viscosity=s.params().kinematic_viscosity("at+a")).admissible


def test_scene_files_are_package_data_inside_the_package():
    assert os.path.dirname(SCENE_DIR) == os.path.dirname(mpcflow.scene.__file__)
    source = os.path.join(os.path.dirname(__file__), os.pardir, "python", "mpcflow", "scenes")
    files = sorted(f for f in os.listdir(SCENE_DIR) if f.endswith(".toml"))
    assert files == sorted(f for f in os.listdir(source) if f.endswith(".toml"))
    assert {"tour.toml", "quick-box.toml", "quick-poiseuille.toml", "quick-constrained.toml",
            "quick-free.toml"} <= set(files)
    for f in files:
        s = shipped_scene(f[:-5])
        assert s.name == f[:-5]
        if s.kind != "box":
            # a shipped scene file runs without --allow-outside-bounds
            d = s.design(viscosity=s.params().kinematic_viscosity(s.fluid.rule))
            assert d.bounds_violation() == "" and not s.run.allow_outside_bounds, f


def test_overrides_are_validated():
    s = Scene.from_dict(minimal_dict())
    t = s.with_overrides({"colloid.r_over_R": 0.2, "run.seed": 9, "name": "lift-r0.2"})
    assert (t.colloid.r_over_R, t.run.seed, t.name) == (0.2, 9, "lift-r0.2")
    with pytest.raises(mpcflow.ParameterError, match=r"colloid\.r_over_R = 0\.9.*\[0, 0\.7\]"):
        s.with_overrides({"colloid.r_over_R": 0.9})
    with pytest.raises(mpcflow.ParameterError, match=r"unknown scene key run\.sed"):
        s.with_overrides({"run.sed": 2})


def _with(path, value):
    d = minimal_dict()
    if "." in path:
        section, key = path.split(".")
        d.setdefault(section, {})[key] = value
    else:
        d[path] = value
    return d


# (what to change, expected pieces of the message: the key's TOML path, the value, the valid range)
BAD = {
    "unknown top-level key": (_with("colour", "red"), ["unknown scene key colour", "name, kind"]),
    "unknown key in a section": (_with("colloid.radius", 2.0), ["unknown scene key colloid.radius",
                                                                "a_over_R, r_over_R"]),
    "unknown section": (_with("thermostat", {"t": 1}), ["unknown scene key thermostat"]),
    "section the kind does not use": (_with("box", {"size": [4, 4, 4]}), ["[box]", "'constrained'"]),
    "missing required key": ({k: v for k, v in minimal_dict().items() if k != "flow"},
                             ["missing scene section [flow]"]),
    "wrong type: string for a number": (_with("fluid.lc", "1.0"), ["fluid.lc = '1.0'", "(0, 100]"]),
    "wrong type: float for an integer": (_with("run.steps", 2000.5), ["run.steps = 2000.5", "an integer"]),
    "wrong type: boolean for a number": (_with("colloid.a_over_R", True), ["colloid.a_over_R = True"]),
    "wrong type: number for a boolean": (_with("channel.ghosts", 1), ["channel.ghosts = 1", "true or false"]),
    "wrong type: bad choice": (_with("fluid.rule", "srd"), ["fluid.rule = 'srd'", "'at+a', 'at-a'"]),
    "wrong type: viscosity": (_with("flow.viscosity", "measured"), ["flow.viscosity = 'measured'",
                                                                    "'formula', 'calibrate'"]),
    "out of range: a/R": (_with("colloid.a_over_R", 1.2), ["colloid.a_over_R = 1.2", "(0, 1)"]),
    "out of range: r/R past the wall": (_with("colloid.r_over_R", 0.8), ["colloid.r_over_R = 0.8", "[0, 0.7]"]),
    "out of range: a/R so large that the start r/R is past the wall": (
        _with("colloid.a_over_R", 0.95), ["colloid.r_over_R = 0.4", "colloid.a_over_R = 0.95", "[0, 0.05]"]),
    "out of range: negative Re": (_with("flow.reynolds", -1.0), ["flow.reynolds = -1.0", "[0, 1000]"]),
    "out of range: seed": (_with("run.seed", -1), ["run.seed = -1", "[0, 2^64)"]),
    "out of range: zero time step": (_with("fluid.dt", 0.0), ["fluid.dt = 0.0", "(0, 10]"]),
    "out of range: sampling beyond the run": (_with("run.sample_every", 5000), ["run.sample_every = 5000",
                                                                               "run.sample_every <= 125"]),
    "out of range: too few samples": (_with("run.sample_every", 1000), ["run.steps = 2000", "at least 16"]),
    "out of range: length not whole cells": (_with("channel.length", 10.5), ["channel.length = 10.5",
                                                                            "multiple of the cell size"]),
    "out of range: radius below a cell": (_with("channel.radius", 0.5), ["channel.radius = 0.5", "one cell"]),
    "out of range: warmup": (_with("run.warmup", "long"), ["run.warmup = 'long'", "'auto'"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_key_value_and_range(case):
    data, pieces = BAD[case]
    with pytest.raises(mpcflow.ParameterError) as info:
        Scene.from_dict(data)
    for piece in pieces:
        assert piece in str(info.value), (case, str(info.value))


def test_bad_input_is_refused_before_any_computation(tmp_path, monkeypatch):
    from mpcflow.fluid import Fluid
    from mpcflow.run import run_scene

    def no_engine(*args, **kwargs):
        raise AssertionError("the engine was started for a bad scene")

    monkeypatch.setattr(Fluid, "channel", classmethod(no_engine))
    monkeypatch.setattr(Fluid, "periodic_box", classmethod(no_engine))
    monkeypatch.setattr("mpcflow.params.calibrate_viscosity", no_engine)
    monkeypatch.setattr("mpcflow.run.calibrate_viscosity", no_engine)
    out = tmp_path / "bad.h5"
    for case in ("unknown key in a section", "wrong type: string for a number", "out of range: a/R"):
        with pytest.raises(mpcflow.ParameterError):
            run_scene(BAD[case][0], out=out, progress=False)
    bad = tmp_path / "bad.toml"
    bad.write_text(MINIMAL.replace("a_over_R = 0.3", "a_over_R = 1.5"))
    with pytest.raises(mpcflow.ParameterError, match=r"colloid\.a_over_R = 1\.5: a number in \(0, 1\) in .*bad\.toml"):
        run_scene(str(bad), out=out, progress=False)
    with pytest.raises(mpcflow.ParameterError, match="not valid TOML"):
        Scene.from_toml("name = ")
    assert not out.exists() and not (tmp_path / "bad.h5.checkpoint").exists()


def test_cli_reports_bad_scene_with_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(MINIMAL + "\n[run]\nsteps = 'many'\n")
    assert cli.main(["run", str(bad), "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err
    assert "run.steps = 'many'" in err and "an integer" in err
    assert cli.main(["run", "no-such-scene"]) == 2
    assert "no shipped scene named 'no-such-scene'" in capsys.readouterr().err
    assert cli.main(["run", "quick-box", "--re", "3"]) == 2
    err = capsys.readouterr().err
    assert "a 'box' scene does not use [flow]" in err and "(given as --re 3)" in err


def test_cli_lists_and_exports_scenes(tmp_path, capsys):
    assert cli.main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "quick-constrained" in out and "paper-free-re40-a0.5" in out and "reduced-free-re10-a0.2" in out
    assert cli.main(["scenes", "--show", "quick-free"]) == 0
    assert Scene.from_toml(capsys.readouterr().out) == load_scene("quick-free")
    assert cli.main(["scenes", "--match", "paper-poiseuille", "--export", str(tmp_path)]) == 0
    files = sorted(os.listdir(tmp_path))
    assert len(files) == len(PAPER_REYNOLDS)
    assert Scene.from_file(tmp_path / "paper-poiseuille-re40.toml") == shipped_scene("paper-poiseuille-re40")


def test_docstring_examples():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = doctest.testmod(mpcflow.scene, verbose=False)
    assert result.attempted > 0 and result.failed == 0
