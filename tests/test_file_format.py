"""docs/file-format.md against the code, both ways: every attribute, dataset, column, key and file the
page names is written (or read) by the code, and everything the code writes is named on the page.

The files come from one tiny campaign (one sweep per kind, runs of 400 steps of about 300
particles, about a second in all), a merge of one of its sweeps, and one run stopped half way (for
its checkpoint); the committed results/*/runs.csv and series files are checked against the page too.
"""

import csv
import dataclasses
import glob
import inspect
import json
import os
import re
import shutil
import warnings

import h5py
import numpy as np
import pytest

from mpcflow import campaign, report, run, scene, sweep
from mpcflow.errors import ParameterError
from mpcflow.scene import Scene, tomllib

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning", "ignore::RuntimeWarning")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC_PATH = os.path.join(ROOT, "docs", "file-format.md")
with open(DOC_PATH, encoding="utf-8") as _f:
    DOC = _f.read()
KINDS = scene.KINDS


# ----------------------------------------------------------------------------------------------
# reading the page


def _section(title):
    """The text under the first heading containing `title`, up to the next heading of the same or a
    higher level (headings inside code blocks do not count)."""
    out, level, fence = [], None, False
    for line in DOC.splitlines():
        if line.startswith("```"):
            fence = not fence
        heading = not fence and re.match(r"^(#+) ", line)
        if heading:
            n = len(heading.group(1))
            if level is not None and n <= level:
                break
            if level is None and title in line:
                level = n
                continue
        if level is not None:
            out.append(line)
    assert level is not None, f"{DOC_PATH} has no heading with {title!r}"
    return "\n".join(out)


def _tables(text):
    """{first header cell: rows} of the tables in `text`; a row is its list of cells."""
    tables, current = {}, None
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if current is None:
                current = tables.setdefault(cells[0], [])
            elif not set("".join(cells)) <= set("-: "):
                current.append(cells)
        else:
            current = None
    return tables


def _names(cell):
    return re.findall(r"`([^`]+)`", cell)


def _words(cell):
    """The backticked plain identifiers of `cell` (no quotes, dots, slashes, dashes)."""
    return [n for n in _names(cell) if re.fullmatch(r"\w+", n)]


def _paragraph(text, start):
    """The paragraph of `text` that begins with `start`."""
    for para in re.split(r"\n\s*\n", text):
        if para.strip().startswith(start):
            return para
    raise AssertionError(f"{DOC_PATH}: no paragraph beginning {start!r}")


def _pattern(path):
    """A documented path (``series/<sweep>/<label>__runNNN.csv``) as a regular expression."""
    rx = re.escape(path).replace("NNN", r"\d{3}")
    return re.sub(r"<[^>]*>", r"[^/]+", rx.replace(r"\<", "<").replace(r"\>", ">"))


def _kinds_of(cell):
    return set(KINDS) if cell.strip() == "all" else {k for k in KINDS if re.search(rf"\b{k}\b", cell)}


def _attrs(node):
    return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in node.attrs.items()}


# ----------------------------------------------------------------------------------------------
# the files: a tiny campaign with one sweep per kind


SCENE = """name = "ff-{kind}"
kind = "{kind}"
[fluid]
lc = 1.0
[run]
seed = 3
steps = 400
warmup = 0
sample_every = 10
checkpoint_every_seconds = 0.0
allow_outside_bounds = true
"""
CHANNEL = '[channel]\nradius = 3.0\nlength = 3.0\n[flow]\nreynolds = 5.0\n'
COLLOID = '[colloid]\na_over_R = 0.3\nr_over_R = 0.3\n'
GRIDS = {"box": None, "poiseuille": '"flow.reynolds" = [5.0]',
         "constrained": '"colloid.r_over_R" = [0.3, 0.0]', "free": '"colloid.r_over_R" = [0.3]'}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    base = tmp_path_factory.mktemp("file-format")
    text = 'name = "ff"\ndescription = "file format"\n'
    for kind, grid in GRIDS.items():
        body = SCENE.format(kind=kind)
        body += '[box]\nsize = [4.0, 4.0, 4.0]\n' if kind == "box" else CHANNEL
        body += COLLOID if kind in ("constrained", "free") else ""
        (base / f"{kind}.toml").write_text(body)
        text += f'\n[[sweep]]\nname = "s-{kind}"\nscene = "{kind}.toml"\nruns = 1\n'
        text += f"[sweep.grid]\n{grid}\n" if grid else ""
    (base / "camp.toml").write_text(text)
    scratch, results = str(base / "scratch"), str(base / "results" / "ff")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rep = campaign.run_campaign(str(base / "camp.toml"), scratch, results, workers=1, threads=1, log=None)
        assert rep.failed == {} and rep.finished_points == 5
        summary = sweep.merge_sweep(os.path.join(scratch, "s-constrained"))
        stopped = str(base / "stopped.h5")
        free = Scene.from_toml((base / "free.toml").read_text())
        s = run.run_scene(free, out=stopped, progress=False, threads=1, stop_after_steps=200)
        assert s.status == "stopped"
    files = {k: sorted(glob.glob(os.path.join(scratch, f"s-{k}", "runs", "*.h5")))[0] for k in KINDS}
    return {"base": str(base), "scratch": scratch, "results": results, "files": files,
            "summary": summary, "stopped": stopped}


# ----------------------------------------------------------------------------------------------
# the run file


def test_root_attributes_are_the_documented_ones(made):
    rows = _tables(_section("### Root attributes"))["attribute"]
    everywhere, only = set(), {}
    for cells in rows:
        names = _names(cells[0])
        m = re.search(r"(\w+) runs only", cells[2])
        for n in names:
            (only.setdefault(m.group(1), set()) if m else everywhere).add(n)
    for kind, path in made["files"].items():
        with h5py.File(path, "r") as f:
            assert set(f.attrs) == everywhere | only.get(kind, set()), kind
            assert f.attrs["format"] == run.FORMAT and f.attrs["format_version"] == run.FORMAT_VERSION
    # the status values: the page's against those the runner writes
    status = next(c for c in rows if _names(c[0]) == ["status"])
    documented = {w for w in _words(status[2]) if w.islower() and "_" not in w}
    src = inspect.getsource(run)
    written = set(re.findall(r'(?:_root_attrs|_flush|_checkpoint)\("(\w+)"\)', src))
    written |= set(re.findall(r'status="(\w+)"', src))
    for a, b in re.findall(r'status = "(\w+)" if [^\n]* else "(\w+)"', src):
        written |= {a, b}
    assert documented == written
    with h5py.File(made["stopped"], "r") as f:
        assert _attrs(f)["status"] == "stopped"


def test_top_level_groups_and_their_attributes(made):
    text = _section("## Run file")
    nodes = set(re.findall(r"`/(\w+)`", text))
    groups = _tables(_section("### Groups"))["group"]
    seen = set()
    for kind, path in made["files"].items():
        with h5py.File(path, "r") as f:
            expect = {"samples", "results"} | ({"bin_edges"} if kind == "poiseuille" else set())
            for g, kinds, attrs in groups:
                if kind in _kinds_of(kinds):
                    expect.add(g.strip("`/"))
                    if g != "`/scene`":
                        assert set(f[g.strip("`")].attrs) == set(_words(attrs)), (kind, g)
            assert set(f) == expect, kind
            seen |= set(f)
            flat = Scene.from_toml(_attrs(f)["scene_toml"]).flat()
            assert set(f["scene"].attrs) == {k for k, v in flat.items() if v is not None}
    assert nodes == seen


def test_samples_datasets_shapes_dtypes_and_units(made):
    rows = _tables(_section("### Samples"))["kinds"]
    for kind, path in made["files"].items():
        with h5py.File(path, "r") as f:
            s = f["samples"]
            S = int(f.attrs["samples"])
            B = int(Scene.from_toml(_attrs(f)["scene_toml"]).output.profile_bins or 0)
            documented = {}
            for kinds, names, shape, dtype, units, _ in rows:
                if kind in _kinds_of(kinds):
                    for n in _names(names):
                        documented[n] = (shape, dtype, _names(units)[0])
            assert set(s) == set(documented), kind
            for n, (shape, dtype, units) in documented.items():
                want = tuple({"S": S, "B": B}.get(x.strip(), None) or int(x)
                             for x in shape.strip("()").split(",") if x.strip())
                assert s[n].shape == want, (kind, n)
                assert str(s[n].dtype) == dtype, (kind, n)
                assert _attrs(s[n])["units"] == units, (kind, n)
                assert _attrs(s[n])["description"], (kind, n)


def test_results_attributes_datasets_and_groups(made):
    rows = _tables(_section("### Results"))["kinds"]
    for kind, path in made["files"].items():
        want = {"attribute": set(), "dataset": set(), "group": set()}
        for kinds, names, stored, _, _ in rows:
            if kind in _kinds_of(kinds):
                want[stored].update(_names(names))
        with h5py.File(path, "r") as f:
            res = f["results"]
            assert set(res.attrs) == want["attribute"], kind
            assert {k for k in res if isinstance(res[k], h5py.Dataset)} == want["dataset"], kind
            assert {k for k in res if isinstance(res[k], h5py.Group)} == want["group"], kind
            assert not any("units" in res[k].attrs for k in res)
            if kind == "poiseuille":
                assert np.array_equal(res["edges"][()], f["bin_edges"][()])
    with h5py.File(made["stopped"], "r") as f:
        assert "results" not in f          # written when the run completes


def test_the_reading_example_runs_and_names_the_rundata_fields(made, tmp_path, monkeypatch, capsys):
    code = re.search(r"```python\n(.*?)```", _section("### Reading a run file"), re.S).group(1)
    shutil.copy(made["files"]["constrained"], tmp_path / "run.h5")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, DOC_PATH, "exec"), {})
    assert "complete" in capsys.readouterr().out
    para = _paragraph(_section("### Reading a run file"), "`mpcflow.run.load_run`")
    fields = set(_words(para.split("`RunData`")[1]))
    assert fields == {f.name for f in dataclasses.fields(run.RunData)}


# ----------------------------------------------------------------------------------------------
# the checkpoint


def test_checkpoint_files_meta_and_engine_header(made):
    text = _section("## Checkpoint")
    ckdir = run.checkpoint_dir(made["stopped"])
    assert ckdir == made["stopped"] + ".checkpoint" and "`<out>.h5.checkpoint/`" in DOC
    files = {_names(c[0])[0] for c in _tables(text)["file"]}
    assert set(os.listdir(ckdir)) == files
    with np.load(os.path.join(ckdir, "samples.npz"), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        arrays = set(z.files) - {"meta"}
    with h5py.File(made["stopped"], "r") as f:
        assert arrays == set(f["samples"])
    para = _paragraph(text, "`meta` holds")
    assert set(_words(para.split("holds", 1)[1])) == set(meta)
    assert set(meta["sampler_state"]) == {"initial_z"} and '{"initial_z": …}' in para
    with open(os.path.join(ckdir, "fluid.ckpt"), "rb") as f:
        blob = f.read()
    rust = open(os.path.join(ROOT, "crates", "mpcflow-core", "src", "checkpoint.rs"), encoding="utf-8").read()
    version = int(re.search(r"pub const FORMAT_VERSION: u32 = (\d+);", rust).group(1))
    assert re.search(r'pub const MAGIC: &\[u8; 8\] = b"MPCFLOW\\0";', rust) and "magic `MPCFLOW\\0`" in text
    assert blob[:8] == b"MPCFLOW\0" and int.from_bytes(blob[8:12], "little") == version
    assert {int(v) for v in re.findall(r"version (\d+)", text)} == {version}
    h = 0xCBF29CE484222325                 # FNV-1a 64 of all bytes before the checksum
    for b in blob[:-8]:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    assert h == int.from_bytes(blob[-8:], "little") and "FNV-1a 64-bit" in text
    # temporary-file prefixes of the atomic writes
    from mpcflow.fluid import Fluid, atomic_write_bytes
    prefixes = {inspect.signature(atomic_write_bytes).parameters["prefix"].default}
    prefixes |= set(re.findall(r'prefix="([^"]+)"', inspect.getsource(Fluid.save_checkpoint)))
    assert {p + "*" for p in prefixes} == {n for n in _names(text) if n.endswith("-*")}
    resume = _paragraph(text, "`--resume` needs")
    keys = _names(resume.split("except for", 1)[1].split("(`mpcflow.run.RESUMABLE_CHANGES`)")[0])
    assert set(keys) == set(run.RESUMABLE_CHANGES)


# ----------------------------------------------------------------------------------------------
# sweep and campaign folders


def _files_under(top):
    return sorted(os.path.relpath(os.path.join(r, f), top) for r, _, fs in os.walk(top) for f in fs)


def test_sweep_folder_manifest_and_summary(made):
    text = _section("## Sweep folder")
    rows = _tables(text)["path"]
    patterns = [_names(c[0])[0] for c in rows]
    folder = os.path.join(made["scratch"], "s-constrained")
    files = _files_under(folder)
    for f in files:
        assert any(re.fullmatch(_pattern(p), f) for p in patterns), f
    for p in patterns:
        assert any(re.fullmatch(_pattern(p), f) for f in files), p
    cell = next(c[1] for c in rows if _names(c[0]) == ["sweep.json"])
    task_part = re.search(r"\(each with ([^)]*)\)", cell).group(1)
    with open(os.path.join(folder, "sweep.json"), encoding="utf-8") as f:
        manifest = json.load(f)
    assert set(_words(cell.replace(task_part, ""))) == set(manifest)
    assert set(_words(task_part)) == set(manifest["tasks"][0])
    assert f'`"{manifest["format"]}"`' in cell
    para = _paragraph(text, "`<label>` joins")
    root_part = re.split(r"and a\s+group", para.split("root attributes", 1)[1])[0]
    with h5py.File(made["summary"], "r") as f:
        assert set(f.attrs) == set(_words(root_part))
        assert f'`"{_attrs(f)["format"]}"`' in para
        fixed = set(_words(re.split(r"and\s+per", para.split("per point with", 1)[1])[0]))
        for label, g in f["points"].items():
            attrs = set(g.attrs)
            assert fixed <= attrs, label
            assert any(a.startswith("override.") for a in attrs), label
            for a in attrs - fixed:
                if a.startswith("override."):
                    continue
                x = re.sub(r"_(error|spread)$", "", a)
                assert {x, x + "_error", x + "_spread"} <= attrs and x in g["runs"], (label, a)


def test_campaign_scratch_and_results_layout(made):
    text = _section("## Campaign folders")
    para = _paragraph(text, "Written by `mpcflow.campaign.run_campaign`")
    documented = set(re.findall(r"`([^`\s]*\.(?:toml|csv|lock))`", para))
    sweep_patterns = [_names(c[0])[0] for c in _tables(_section("## Sweep folder"))["path"]]
    scratch = [p for p in documented if p == ".lock"] + ["<sweep>/" + p for p in sweep_patterns]
    results = documented - {".lock"}
    for f in _files_under(made["scratch"]):
        assert any(re.fullmatch(_pattern(p), f) for p in scratch), f
    have = _files_under(made["results"])
    for f in have:
        assert any(re.fullmatch(_pattern(p), f) for p in results), f
    for p in results:
        assert any(re.fullmatch(_pattern(p), f) for f in have), p
    copy = tomllib.loads(open(os.path.join(made["results"], "campaign.toml"), encoding="utf-8").read())
    for sw in copy["sweep"]:          # scene references as given, defaults filled in
        assert sw["scene"].endswith(".toml") and "runs" in sw and "min_runs" in sw


def _header(path):
    with open(path, newline="", encoding="utf-8") as f:
        return next(csv.reader(f))


def _column_entries():
    rows = _tables(_section("## Campaign folders"))["column"]
    return rows, [n for c in rows for n in _names(c[0])]


def _matches(entry, column):
    return re.fullmatch(re.sub(r"<[^>]*>", ".+", re.escape(entry).replace(r"\<", "<").replace(r"\>", ">")),
                        column) is not None


def test_runs_csv_columns_both_ways(made):
    rows, entries = _column_entries()
    tiny = _header(os.path.join(made["results"], campaign.RUNS_CSV))
    committed = [_header(p) for p in sorted(glob.glob(os.path.join(ROOT, "results", "*", campaign.RUNS_CSV)))]
    assert committed, "no committed results/*/runs.csv"
    for header in [tiny] + committed:
        assert header[:7] == entries[:7]                   # the leading columns, in order
        assert header[7:] == sorted(header[7:])            # then by name
        for col in header:
            assert any(_matches(e, col) for e in entries), f"runs.csv column {col} is not on the page"
    for e in entries:
        assert any(_matches(e, col) for col in tiny), f"the page names {e}, which no run writes"
    scene_row = next(c for c in rows if _names(c[0]) == ["scene.<key>"])
    assert _names(scene_row[2].split(":", 1)[1]) == list(campaign.SCENE_COLUMNS)
    # the group columns are the numeric attributes of the run's /results groups
    with h5py.File(made["files"]["poiseuille"], "r") as f:
        for g, node in f["results"].items():
            if isinstance(node, h5py.Group):
                numeric = {k for k, v in node.attrs.items()
                           if isinstance(v, (int, float, np.number)) and not isinstance(v, (bool, np.bool_))}
                assert {c.split(".", 1)[1] for c in tiny if c.startswith(g + ".")} == numeric, g
    table = campaign.read_runs(made["results"])
    assert [(r["sweep"], r["label"], r["run"]) for r in table] == \
        sorted((r["sweep"], r["label"], r["run"]) for r in table)
    with open(os.path.join(made["results"], campaign.RUNS_CSV), newline="", encoding="utf-8") as f:
        cells = {row["scene.colloid.neutral_buoyancy"] for row in csv.DictReader(f)}
    assert cells <= {"true", "false", ""} and cells & {"true", "false"}


def test_series_files_both_ways(made):
    rows = _tables(_section("## Campaign folders"))["kind"]
    documented = {kind: _names(cols) for kind, per, cols, _ in rows}
    per_row = {kind: per for kind, per, cols, _ in rows}
    assert set(documented) == set(KINDS)
    for r in campaign.read_runs(made["results"]):
        path = campaign.series_path(made["results"], r["sweep"], r["label"], int(r["run"]))
        assert _header(path) == documented[r["kind"]], r["kind"]
        data = campaign.read_series(path)
        n = len(next(iter(data.values())))
        with h5py.File(made["files"][r["kind"]], "r") as f:
            bins = f["bin_edges"].shape[0] - 1 if "bin_edges" in f else None
        assert n == (r["samples"] if per_row[r["kind"]] == "sample" else bins), r["kind"]
    for results in glob.glob(os.path.join(ROOT, "results", "*")):
        for r in campaign.read_runs(results):
            path = campaign.series_path(results, r["sweep"], r["label"], int(r["run"]))
            if os.path.isfile(path):      # (a folder being committed may lack a file for a moment)
                assert _header(path) == documented[r["kind"]], path


# ----------------------------------------------------------------------------------------------
# TOML inputs and the other files


def test_scene_sections_keys_and_kinds():
    rows = _tables(_section("## Scene TOML"))["section"]
    seen = set()
    for sec, kinds, keys in rows:
        name = _names(sec)[0].strip("[]") if _names(sec) else None
        if name is None:
            assert sec == "top level" and _kinds_of(kinds) == set(KINDS)
            assert set(_names(keys)) == set(scene.TOP_KEYS)
            continue
        seen.add(name)
        assert set(_names(keys)) == set(scene.SECTION_KEYS[name]), name
        users = {k for k in KINDS if name in scene.SECTIONS[k]}
        assert _kinds_of(kinds) == users, name
        required = {name in scene.REQUIRED_SECTIONS[k] for k in users}
        assert required == {"(required)" in kinds} and ("(optional)" in kinds) != ("(required)" in kinds), name
    assert seen == set(scene.SECTION_KEYS)
    for path in glob.glob(os.path.join(os.path.dirname(scene.__file__), "scenes", "*.toml")):
        with open(path, "rb") as f:
            data = tomllib.load(f)
        for key, value in data.items():
            assert key in scene.TOP_KEYS or (key in seen and set(value) <= set(scene.SECTION_KEYS[key])), path


def _unknown_key_message(path, text):
    """The error load_campaign gives for a campaign file with an unknown key (it lists the valid ones)."""
    path.write_text(text)
    with pytest.raises(ParameterError) as e:
        campaign.load_campaign(str(path))
    return str(e.value)


def test_campaign_toml_keys(tmp_path):
    rows = {t: _names(keys) for t, keys in _tables(_section("## Campaign TOML"))["table"]}
    msg = _unknown_key_message(tmp_path / "top.toml", 'name = "x"\nbogus = 1\n')
    top = re.search(r"top-level keys are ([\w, ]+)", msg).group(1)
    msg = _unknown_key_message(tmp_path / "defaults.toml", 'name = "x"\n[defaults]\nbogus = 1\n')
    defaults = re.search(r"keys of \[defaults\] are ([\w, ]+)", msg).group(1)
    assert set(rows) == {"top level", "`[defaults]`", "`[[sweep]]`", "`[sweep.target]`"}
    assert rows["top level"] == top.split(", ")
    assert rows["`[defaults]`"] == defaults.split(", ")
    assert rows["`[[sweep]]`"] == list(campaign.SWEEP_KEYS)
    assert rows["`[sweep.target]`"] == list(campaign.TARGET_KEYS)
    for path in glob.glob(os.path.join(campaign.CAMPAIGN_DIR, "*.toml")):
        with open(path, "rb") as f:
            data = tomllib.load(f)
        assert set(data) <= set(rows["top level"]) and set(data.get("defaults", {})) <= set(rows["`[defaults]`"])
        for sw in data["sweep"]:
            assert set(sw) <= set(rows["`[[sweep]]`"]), path
            assert set(sw.get("target", {})) <= set(rows["`[sweep.target]`"]), path


def test_report_files():
    text = _section("## Other files")
    named = set(re.findall(r"`([^`\s]+\.(?:md|csv|json))`", text))
    assert named == set(report._TABLES) | {report.REPORT_MANIFEST}
