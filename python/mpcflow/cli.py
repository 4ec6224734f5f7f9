"""mpcflow: multi-particle collision dynamics of a colloid in pressure-driven pipe flow.

    mpcflow run SCENE [--out FILE.h5] [--resume] [--force] [--steps N] [--seed S] [--set KEY=VALUE ...]
                      [--threads T] [--max-seconds S] [--quiet]
    mpcflow scenes [--kind KIND] [--match TEXT] [--show NAME] [--export DIR]
    mpcflow sweep ...      (ensembles and sweeps: mpcflow.sweep.main)
    mpcflow report ...     (figures and tables from saved results: mpcflow.report.main)
    mpcflow reproduce ...  (a campaign of sweeps until each point is good enough: mpcflow.campaign.main)

SCENE is a TOML file or the name of a shipped scene (``mpcflow scenes`` lists them; the format is in
:mod:`mpcflow.scene`). ``run SCENE`` writes the HDF5 file of :mod:`mpcflow.run` with a progress bar
on stderr and checkpoints in FILE.h5.checkpoint/; ``--resume`` continues a killed or stopped run bit
for bit (or extends a finished one with a larger ``--steps``). Exit codes: 0 done, 2 bad input or a
state error, 3 stopped cleanly by ``--max-seconds`` (resume it later).

The built-in scenes of the earlier command line stay as they were:

    mpcflow run [box] [--steps N] [--box LX LY LZ] [--seed S] [--rule at+a|at-a] [--threads T]
    mpcflow run poiseuille [--re RE] [--radius R] [--length L] [--lc LC] [--dt DT] [--steps N]
                           [--bounce exact|halves] [--no-ghosts] [--viscosity NU] [--out FILE.h5]
    mpcflow run constrained|free [--re RE] [--a A_OVER_R] [--r R_OVER_R] [--radius R] [--length L]
                                 [--lc LC] [--seed S] [--steps N] [--every K] [--out FILE.h5]
    mpcflow params [--lc LC] [--n N] [--dt DT]

``run box``, the default scene (about 10 s on 2 cores), equilibrates an MPCD fluid in a periodic
box and reports temperature and momentum with their errors, and the speed in particle-steps/s.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from .errors import MpcflowError


def _run_box(args):
    from . import Params
    from .fluid import Fluid

    params = Params(lc=args.lc, n=args.n, dt=args.dt)
    fluid = Fluid.periodic_box(params, box=args.box, seed=args.seed, rule=args.rule,
                               threads=args.threads)
    print(f"mpcflow: periodic box {tuple(args.box)}, {fluid.particle_count} particles, "
          f"{fluid.cell_count} cells, rule {args.rule}, seed {args.seed}")
    print(f"  theory (Noguchi-Gompper): nu = {params.kinematic_viscosity(args.rule):.4f}, "
          f"D = {params.self_diffusion(args.rule):.4f}, Sc = {params.schmidt(args.rule):.2f}, "
          f"lambda = {params.mean_free_path:.3f}")
    samples = max(args.steps // args.every, 1)
    temps = np.empty(samples)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for k in range(samples):
        fluid.step(args.every)
        temps[k] = fluid.temperature()
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    steps = samples * args.every
    # Temperature samples of a fluid at rest are nearly independent after a few steps; the error
    # of their mean is the sample spread over sqrt(samples).
    terr = temps.std(ddof=1) / np.sqrt(samples) if samples > 1 else float("nan")
    p = fluid.momentum()
    rate = fluid.particle_count * steps / wall
    print(f"  {steps} steps in {wall:.2f} s wall ({cpu:.2f} s CPU): {rate / 1e6:.1f} M particle-steps/s")
    print(f"  temperature {temps.mean():.5f} +- {terr:.5f} (kBT = {params.kbt})")
    print(f"  total momentum ({p[0]:.3e}, {p[1]:.3e}, {p[2]:.3e})")
    return 0


def _run_poiseuille(args):
    from .poiseuille import run_poiseuille, write_hdf5

    def progress(done, total):
        print(f"\r  step {done}/{total}", end="", file=sys.stderr, flush=True)

    res = run_poiseuille(args.re, radius=args.radius, length=args.length, lc=args.lc, dt=args.dt,
                         n=args.n, rule=args.rule, viscosity=args.viscosity, seed=args.seed,
                         steps=args.steps, warmup=args.warmup, sample_every=args.every,
                         bounce=args.bounce, ghosts=not args.no_ghosts, threads=args.threads,
                         progress=progress)
    print(file=sys.stderr)
    print(res.summary())
    print("  r_mid     density   velocity +- err      temperature")
    mid = 0.5 * (res.edges[1:] + res.edges[:-1])
    for k in range(mid.size):
        print(f"  {mid[k]:6.3f}  {res.density[k]:8.4f}  {res.velocity[k]:9.5f} +- {res.velocity_error[k]:.5f}"
              f"  {res.temperature[k]:.4f} +- {res.temperature_error[k]:.4f}")
    if args.out:
        write_hdf5(res, args.out)
        print(f"  profile written to {args.out}")
    return 0


def _run_colloid(args):
    import dataclasses

    from .colloid import run_constrained, run_free

    def progress(done, total):
        print(f"\r  step {done}/{total}", end="", file=sys.stderr, flush=True)

    kw = dict(radius=args.radius, length=args.length, lc=args.lc, dt=args.dt, n=args.n, rule=args.rule,
              viscosity=args.viscosity, seed=args.seed, steps=args.steps, warmup=args.warmup,
              sample_every=args.every, neutral_buoyancy=args.neutral_buoyancy,
              axial_force=args.axial_force, threads=args.threads, progress=progress)
    run = run_constrained if args.scene == "constrained" else run_free
    res = run(args.re, args.a, args.r, **kw)
    print(file=sys.stderr)
    print(res.summary())
    if args.out:
        import h5py

        from . import __version__

        with h5py.File(args.out, "w") as f:
            f.attrs["mpcflow_version"] = __version__
            f.attrs["scene"] = args.scene
            for key, value in vars(args).items():
                if isinstance(value, (int, float, str, bool)) and key not in ("command",):
                    f.attrs["arg_" + key] = value
            for key, value in dataclasses.asdict(res.setup.design).items():
                if isinstance(value, (int, float, str, bool, np.number)):
                    f.attrs["design_" + key] = value
            for field in dataclasses.fields(res):
                value = getattr(res, field.name)
                if isinstance(value, np.ndarray):
                    f.create_dataset(field.name, data=value)
                elif isinstance(value, (int, float, np.number)):
                    f.attrs[field.name] = value
        print(f"  results written to {args.out}")
    return 0


def _params(args):
    from . import Params

    p = Params(lc=args.lc, n=args.n, dt=args.dt)
    for rule in ("at+a", "at-a"):
        c, s, d = p.occupation_factors(rule)
        print(f"{rule}: nu = {p.kinematic_viscosity(rule):.4f}  D = {p.self_diffusion(rule):.4f}  "
              f"Sc = {p.schmidt(rule):.3f}  c = {c:.4f} s = {s:.4f} d = {d:.4f}")
    print(f"lambda = {p.mean_free_path:.4f}  c_s = {p.sound_speed:.4f}  rho = {p.density:.4f}")
    return 0


LEGACY_SCENES = ("box", "poiseuille", "constrained", "free")
#: defaults of the options of the built-in scenes (None in the parser, so that their use with a scene
#: file can be detected)
LEGACY_DEFAULTS = {
    "every": 10, "box": [20.0, 20.0, 20.0], "re": 10.0, "radius": 10.0, "length": 10.0, "warmup": None,
    "bounce": "exact", "no_ghosts": False, "viscosity": None, "a": 0.3, "r": 0.5,
    "neutral_buoyancy": False, "axial_force": 0.0, "lc": 1.0, "n": 10.0, "dt": 0.1, "seed": 1,
    "rule": "at+a",
}
EXIT_STOPPED = 3


def _parse_override(text):
    """``section.key=value`` with a TOML value (``0.2``, ``"halves"``, ``true``, ``[1, 2, 3]``);
    a bare word is taken as a string."""
    from .errors import ParameterError
    from .scene import tomllib

    if "=" not in text:
        raise ParameterError(f"invalid option --set {text!r}: KEY=VALUE, e.g. --set colloid.r_over_R=0.2")
    key, value = text.split("=", 1)
    key = key.strip()
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed


def _run_scene_file(args):
    from .errors import ParameterError
    from .run import load_run, run_scene, summarize
    from .scene import load_scene

    used = [k for k in LEGACY_DEFAULTS if getattr(args, k) is not None and k != "seed"]
    if used:
        opt = "--" + used[0].replace("_", "-")
        raise ParameterError(f"option {opt} applies to the built-in scenes ({', '.join(LEGACY_SCENES)}), "
                             f"not to the scene {args.scene!r}: set it in the scene file or with "
                             "--set section.key=value")
    scene = load_scene(args.scene)
    overrides = dict(_parse_override(t) for t in args.set or [])
    if args.seed is not None:
        overrides["run.seed"] = args.seed
    if overrides:
        scene = scene.with_overrides(overrides)
    summary = run_scene(scene, out=args.out, resume=args.resume, force=args.force, steps=args.steps,
                        threads=args.threads, progress=not args.quiet, max_seconds=args.max_seconds)
    print(summarize(load_run(summary.path)))
    if summary.status == "stopped":
        again = " ".join(f"--set {t}" for t in args.set or [])
        again += f" --seed {args.seed}" if args.seed is not None else ""
        print(f"  stopped after {summary.steps_done} steps; continue with: mpcflow run {args.scene} "
              f"--out {summary.path} --resume{' ' + again.strip() if again.strip() else ''}")
        return EXIT_STOPPED
    return 0


def _scenes(args):
    import math

    from .scene import export_scenes, load_scene, scene_names

    if args.show:
        print(load_scene(args.show).to_toml(), end="")
        return 0
    names = [n for n in scene_names() if (not args.match or args.match in n)]
    scenes = [load_scene(n) for n in names]
    if args.kind:
        scenes = [s for s in scenes if s.kind == args.kind]
    if args.export:
        paths = export_scenes(args.export, [s.name for s in scenes])
        print(f"wrote {len(paths)} scene files to {args.export}")
        return 0
    print(f"{'name':<34} {'kind':<11} {'R':>5} {'L':>6} {'lc':>5} {'Re':>5} {'a/R':>4} {'r/R':>5} "
          f"{'particles':>9} {'steps':>7} {'Ma':>6}  nu")
    for s in scenes:
        if s.kind == "box":
            print(f"{s.name:<34} {s.kind:<11} {'box ' + 'x'.join(f'{x:g}' for x in s.box.size):>12} "
                  f"{s.fluid.lc:>5g} {'':>5} {'':>4} {'':>5} {s.particle_estimate():>9.3g} {s.run.steps:>7}")
            continue
        nu = s.flow.viscosity if isinstance(s.flow.viscosity, float) else \
            s.params().kinematic_viscosity(s.fluid.rule)  # formula value also for "calibrate"
        d = s.design(viscosity=nu)
        flag = "!" if not d.admissible else " "
        a = f"{s.colloid.a_over_R:g}" if s.colloid else ""
        r = f"{s.colloid.r_over_R:g}" if s.colloid else ""
        print(f"{s.name:<34} {s.kind:<11} {s.channel.radius:>5g} {s.channel.length:>6g} {s.fluid.lc:>5g} "
              f"{s.flow.reynolds:>5g} {a:>4} {r:>5} {s.particle_estimate():>9.3g} {s.run.steps:>7} "
              f"{d.mach:>5.3f}{flag} {s.flow.viscosity}")
    print(f"{len(scenes)} scenes; '!' = outside Ma < 0.3 or Sc > 5 (Ma from the formula viscosity). "
          "`mpcflow scenes --show NAME` prints one as TOML.")
    return 0


def _delegate(command, argv):
    import importlib
    import importlib.util

    name = f"mpcflow.{command}"
    if importlib.util.find_spec(name) is None:
        print(f"mpcflow: error: 'mpcflow {command}' is not available yet (the module {name} does not "
              "exist in this installation)", file=sys.stderr)
        return 2
    return importlib.import_module(name).main(argv)


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("sweep", "report"):
        return _delegate(argv[0], argv[1:])
    if argv and argv[0] == "reproduce":
        return _delegate("campaign", argv[1:])
    parser = argparse.ArgumentParser(prog="mpcflow", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="run a scene (a TOML file, a shipped scene name, or a built-in scene)",
                         description="Run SCENE: a TOML file, a shipped scene (`mpcflow scenes`), or one "
                                     "of the built-in scenes box, poiseuille, constrained, free.")
    run.add_argument("scene", nargs="?", default="box",
                     help="TOML file or shipped scene name; or box|poiseuille|constrained|free")
    g = run.add_argument_group("scene files and shipped scenes")
    g.add_argument("--resume", action="store_true",
                   help="continue from the last checkpoint (bit for bit); extend a finished run with --steps")
    g.add_argument("--force", action="store_true", help="overwrite an existing output file")
    g.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set colloid.r_over_R=0.2 (repeatable)")
    g.add_argument("--max-seconds", type=float, default=None,
                   help="stop cleanly after this wall time (checkpoint, exit code 3); resume later")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g = run.add_argument_group("all scenes")
    g.add_argument("--steps", type=int, default=None,
                   help="sampled steps (overrides run.steps); built-in: 2000 (box), 20000 (others)")
    g.add_argument("--out", default=None, help="HDF5 output file (default: output.path or NAME.h5)")
    g.add_argument("--seed", type=int, default=None, help="random seed (overrides run.seed)")
    g.add_argument("--threads", type=int, default=None)
    g = run.add_argument_group("built-in scenes only (box, poiseuille, constrained, free)")
    g.add_argument("--every", type=int, default=None, help="sample every this many steps")
    g.add_argument("--box", type=float, nargs=3, default=None)
    g.add_argument("--re", type=float, default=None, help="Reynolds number (poiseuille)")
    g.add_argument("--radius", type=float, default=None, help="channel radius (poiseuille)")
    g.add_argument("--length", type=float, default=None, help="channel length (poiseuille)")
    g.add_argument("--warmup", type=int, default=None, help="warm-up steps (poiseuille)")
    g.add_argument("--bounce", default=None, choices=["exact", "halves"])
    g.add_argument("--no-ghosts", action="store_true", default=None, help="no ghost particles at the wall")
    g.add_argument("--viscosity", type=float, default=None,
                   help="nu for Re -> g (default: kinetic-theory formula)")
    g.add_argument("--a", type=float, default=None, help="colloid radius a/R (constrained, free)")
    g.add_argument("--r", type=float, default=None, help="radial position r/R (start for free)")
    g.add_argument("--neutral-buoyancy", action="store_true", default=None, help="apply M g to the colloid")
    g.add_argument("--axial-force", type=float, default=None, help="extra axial force on the colloid")
    g.add_argument("--lc", type=float, default=None)
    g.add_argument("--n", type=float, default=None)
    g.add_argument("--dt", type=float, default=None)
    g.add_argument("--rule", default=None)
    par = sub.add_parser("params", help="print derived fluid parameters")
    par.add_argument("--lc", type=float, default=1.25)
    par.add_argument("--n", type=float, default=10.0)
    par.add_argument("--dt", type=float, default=0.1)
    sc = sub.add_parser("scenes", help="list the shipped scenes")
    sc.add_argument("--kind", choices=["box", "poiseuille", "constrained", "free"], default=None)
    sc.add_argument("--match", default=None, help="only names containing this text")
    sc.add_argument("--show", default=None, metavar="NAME", help="print one scene as TOML")
    sc.add_argument("--export", default=None, metavar="DIR", help="write the (selected) scenes as TOML files")
    sub.add_parser("sweep", help="ensembles and sweeps (mpcflow.sweep)", add_help=False)
    sub.add_parser("report", help="figures and tables from saved results (mpcflow.report)", add_help=False)
    sub.add_parser("reproduce", help="run a campaign: the sweeps of a set of figures (mpcflow.campaign)",
                   add_help=False)
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run"] + argv)
    try:
        if args.command == "run":
            if args.scene not in LEGACY_SCENES:
                return _run_scene_file(args)
            for key, value in LEGACY_DEFAULTS.items():
                if getattr(args, key) is None:
                    setattr(args, key, value)
            if args.resume or args.force or args.set or args.max_seconds is not None:
                print(f"mpcflow: error: --resume, --force, --set and --max-seconds need a scene file or a "
                      f"shipped scene (e.g. quick-{args.scene}), not the built-in {args.scene!r}",
                      file=sys.stderr)
                return 2
            if args.scene == "poiseuille":
                args.steps = 20000 if args.steps is None else args.steps
                return _run_poiseuille(args)
            if args.scene in ("constrained", "free"):
                args.steps = 20000 if args.steps is None else args.steps
                if args.every == 10:
                    args.every = 100 if args.scene == "constrained" else 1000
                return _run_colloid(args)
            args.steps = 2000 if args.steps is None else args.steps
            return _run_box(args)
        if args.command == "scenes":
            return _scenes(args)
        return _params(args)
    except MpcflowError as e:
        print(f"mpcflow: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
