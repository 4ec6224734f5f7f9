"""mpcflow: multi-particle collision dynamics of a colloid in pressure-driven pipe flow.

    mpcflow run [SCENE] [--out FILE.h5] [--resume] [--force] [--steps N] [--seed S] [--set KEY=VALUE ...]
                        [--threads T] [--max-seconds S] [--allow-outside-bounds] [--quiet] [shortcuts]
    mpcflow scenes [--kind KIND] [--match TEXT] [--show NAME] [--export DIR]
    mpcflow params [--lc LC] [--n N] [--dt DT]
    mpcflow sweep ...      (ensembles and sweeps: mpcflow.sweep.main)
    mpcflow report ...     (figures and tables from saved results: mpcflow.report.main)
    mpcflow reproduce ...  (a campaign of sweeps until each point is good enough: mpcflow.campaign.main)

SCENE is a TOML file or the name of a shipped scene (``mpcflow scenes`` lists them; the format is in
:mod:`mpcflow.scene`); without one, ``run`` runs the scene ``tour`` (a free sphere in the channel,
about a minute on two cores). ``box``, ``poiseuille``, ``constrained`` and ``free`` name the
shipped scenes ``quick-box`` … ``quick-free``. The shortcut options (``--re``, ``--a``, ``--r``,
``--radius``, …) set one scene key each, as ``--set`` does. Every run writes the HDF5 file of
:mod:`mpcflow.run` (which ``mpcflow report`` reads) with a progress bar on stderr and checkpoints in
FILE.h5.checkpoint/; ``--resume`` continues a stopped or killed run bit for bit (or extends a
finished one with a larger ``--steps``).

Exit codes: 0 done, 2 bad input or a state error, 3 stopped cleanly by ``--max-seconds`` (resume it
later), 130 / 143 stopped by SIGINT (Ctrl-C) / SIGTERM with a checkpoint (resume it later), 1 an
internal error.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from .errors import MpcflowError, ParameterError
from .scene import export_scenes, load_scene, scene_names, tomllib

#: the scene of a bare ``mpcflow run``
DEFAULT_SCENE = "tour"
#: the built-in names and the shipped scenes they stand for
ALIASES = {"box": "quick-box", "poiseuille": "quick-poiseuille", "constrained": "quick-constrained",
           "free": "quick-free"}
EXIT_STOPPED = 3
EXIT_INTERNAL = 1

#: shortcut option → (scene key, help); each sets that key as ``--set KEY=VALUE`` would
SHORTCUTS = {
    "re": ("flow.reynolds", "Reynolds number Re = 2 R u_max / nu"),
    "viscosity": ("flow.viscosity", "nu that turns Re into the body force: a number, formula or calibrate"),
    "radius": ("channel.radius", "channel radius R (a multiple of lc)"),
    "length": ("channel.length", "channel length L (a multiple of lc)"),
    "bounce": ("channel.bounce", "wall bounce-back: exact or halves"),
    "a": ("colloid.a_over_R", "sphere radius a/R (constrained, free)"),
    "r": ("colloid.r_over_R", "radial position r/R (held there, or the start of a free sphere)"),
    "axial_force": ("colloid.axial_force", "extra axial force on the sphere"),
    "lc": ("fluid.lc", "collision cell size"),
    "n": ("fluid.n", "mean particles per cell"),
    "dt": ("fluid.dt", "time step"),
    "rule": ("fluid.rule", "collision rule: at+a or at-a"),
    "warmup": ("run.warmup", "warm-up steps before sampling: an integer or auto"),
    "every": ("run.sample_every", "steps per sample"),
}


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _parse_value(text):
    """A TOML value (``0.2``, ``"halves"``, ``true``, ``[1, 2, 3]``); a bare word is a string."""

    try:
        return tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def _parse_override(text):
    """``section.key=value`` → (key, value)."""
    if "=" not in text:
        raise ParameterError(f"invalid option --set {text!r}: KEY=VALUE, e.g. --set colloid.r_over_R=0.2")
    key, value = text.split("=", 1)
    return key.strip(), _parse_value(value)


def _overrides(args):
    """(overrides, origins): scene key → value, and key → the option that gave it."""
    values, origins = {}, {}
    for text in args.set or []:
        key, value = _parse_override(text)
        values[key], origins[key] = value, f"--set {text}"
    for opt, (key, _) in SHORTCUTS.items():
        text = getattr(args, opt)
        if text is not None:
            values[key], origins[key] = _parse_value(text), f"--{opt.replace('_', '-')} {text}"
    if args.box is not None:
        values["box.size"], origins["box.size"] = list(args.box), "--box " + " ".join(f"{x:g}" for x in args.box)
    if args.neutral_buoyancy:
        values["colloid.neutral_buoyancy"] = True
        origins["colloid.neutral_buoyancy"] = "--neutral-buoyancy"
    if args.no_ghosts:
        values["channel.ghosts"], origins["channel.ghosts"] = False, "--no-ghosts"
    if args.seed is not None:
        values["run.seed"], origins["run.seed"] = args.seed, f"--seed {args.seed}"
    if args.allow_outside_bounds:
        values["run.allow_outside_bounds"] = True
        origins["run.allow_outside_bounds"] = "--allow-outside-bounds"
    return values, origins


def _again(argv):
    """The command line to continue a stopped run: the same options plus --resume."""
    words = [w for w in argv if w not in ("--resume", "--force")]
    return "mpcflow " + " ".join(words) + " --resume"


def _run(args, argv):
    from .run import checkpoint_dir, load_run, run_scene, summarize

    name = args.scene or DEFAULT_SCENE
    name = ALIASES.get(name, name)
    scene = load_scene(name)
    values, origins = _overrides(args)
    if args.steps is not None:
        values["run.steps"], origins["run.steps"] = args.steps, f"--steps {args.steps}"
    if values:
        scene = scene.with_overrides(values, origins)
    out = args.out if args.out is not None else scene.output_path()
    if args.resume and not os.path.exists(out) and not os.path.isdir(checkpoint_dir(out)):
        raise ParameterError(f"--resume: nothing to resume at {out} (no such file and no checkpoint "
                             f"{checkpoint_dir(out)}); check the path (--out), or leave out --resume to "
                             "start a new run")
    if args.threads is not None:
        if args.threads < 1:
            raise ParameterError(f"invalid option --threads {args.threads}: an integer >= 1 (default: all cores)")
        cores = _available_cores()
        if args.threads > cores:
            print(f"mpcflow: warning: --threads {args.threads} is more than the {cores} cores available; "
                  "the run is slower (its results do not depend on the thread count)", file=sys.stderr)
    summary = run_scene(scene, out=out, resume=args.resume, force=args.force, threads=args.threads,
                        progress=not args.quiet, max_seconds=args.max_seconds, handle_signals=True)
    data = load_run(summary.path)
    print(summarize(data))
    if summary.status in ("stopped", "interrupted"):
        why = "--max-seconds" if summary.status == "stopped" else \
            {2: "SIGINT", 15: "SIGTERM"}.get(summary.signal, f"signal {summary.signal}")
        print(f"  {summary.status} by {why} after {summary.steps_done} steps (checkpoint written); "
              f"continue with: {_again(argv)}")
        return EXIT_STOPPED if summary.status == "stopped" else 128 + int(summary.signal or 2)
    print(f"  the figures and tables of this run: mpcflow report {summary.path} --out "
          f"{os.path.splitext(summary.path)[0]}-report")
    return 0


def _params(args):
    from . import Params

    p = Params(lc=args.lc, n=args.n, dt=args.dt)
    print(f"MPCD fluid lc = {p.lc:g}, n = {p.n:g} particles per cell, dt = {p.dt:g}, m = {p.m:g}, "
          f"kBT = {p.kbt:g} (kinetic theory, Noguchi & Gompper; paper eqs. 4-5)")
    print(f"  rho = {p.density:.4g} (mass density n m / lc^3), c_s = {p.sound_speed:.4g} (speed of sound), "
          f"lambda = {p.mean_free_path:.4g} (mean free path dt (kBT/m)^1/2; lambda/lc = "
          f"{p.mean_free_path / p.lc:.3g})")
    print("  rule   nu (kinematic viscosity)  D (self-diffusion)  Sc = nu/D   c, s, d (occupation factors "
          "of the viscosity and diffusion sums)")
    for rule in ("at+a", "at-a"):
        c, s, d = p.occupation_factors(rule)
        print(f"  {rule:<5}  {p.kinematic_viscosity(rule):<24.4f}  {p.self_diffusion(rule):<18.4f}  "
              f"{p.schmidt(rule):<9.3f}  {c:.4f}, {s:.4f}, {d:.4f}")
    print("  a channel at Reynolds number Re and radius R then has u_max = Re nu / (2R) and Ma = u_max / c_s "
          "(`mpcflow scenes` flags scenes outside Ma < 0.3 or Sc > 5)")
    return 0


def _scenes(args):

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
    print(f"{len(scenes)} scenes; '!' = outside Ma < 0.3 or Sc > 5 (Ma from the formula viscosity): refused "
          "unless --allow-outside-bounds. `mpcflow scenes --show NAME` prints one as TOML.")
    return 0


def _delegate(command, argv):
    import importlib

    return importlib.import_module(f"mpcflow.{command}").main(argv)


def _parser():
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="mpcflow", description=__doc__.splitlines()[0],
        epilog="`mpcflow COMMAND --help` describes each command; `mpcflow run` runs the default scene.")
    parser.add_argument("--version", action="version", version=f"mpcflow {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser(
        "run", help="run a scene (default: tour, a free sphere in the channel, about a minute)",
        description="Run SCENE: a TOML file or a shipped scene (`mpcflow scenes`); box, poiseuille, "
                    "constrained and free stand for quick-box ... quick-free. Without SCENE: tour.")
    run.add_argument("scene", nargs="?", default=None, metavar="SCENE",
                     help=f"TOML file or shipped scene name (default: {DEFAULT_SCENE})")
    g = run.add_argument_group("the run")
    g.add_argument("--out", default=None, metavar="FILE.h5",
                   help="HDF5 output file (default: output.path of the scene, or NAME.h5)")
    g.add_argument("--resume", action="store_true",
                   help="continue from the last checkpoint (bit for bit); extend a finished run with --steps")
    g.add_argument("--force", action="store_true", help="overwrite an existing output file")
    g.add_argument("--steps", type=int, default=None, metavar="N", help="sampled steps (sets run.steps)")
    g.add_argument("--seed", type=int, default=None, metavar="S", help="random seed (sets run.seed)")
    g.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="set a scene key, e.g. --set colloid.r_over_R=0.2 (repeatable)")
    g.add_argument("--threads", type=int, default=None, metavar="T",
                   help="engine threads (default: all cores; results do not depend on it)")
    g.add_argument("--max-seconds", type=float, default=None, metavar="S",
                   help="stop cleanly after this wall time (checkpoint, exit code 3); resume later")
    g.add_argument("--allow-outside-bounds", action="store_true",
                   help="run even if Ma >= 0.3 or Sc <= 5 (refused otherwise; the file records it)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g = run.add_argument_group("shortcuts: each sets one scene key")
    for opt, (key, text) in SHORTCUTS.items():
        g.add_argument("--" + opt.replace("_", "-"), dest=opt, default=None, metavar="VALUE",
                       help=f"{text} ({key})")
    g.add_argument("--box", nargs=3, type=float, default=None, metavar=("LX", "LY", "LZ"),
                   help="box size (box.size)")
    g.add_argument("--neutral-buoyancy", action="store_true",
                   help="apply the force M g to the sphere, as on the fluid (colloid.neutral_buoyancy)")
    g.add_argument("--no-ghosts", action="store_true", help="no ghost particles at the wall (channel.ghosts)")
    par = sub.add_parser("params", help="the fluid's transport coefficients from kinetic theory",
                         description="Viscosity, diffusion, Schmidt number, sound speed and mean free "
                                     "path of an MPCD fluid (m = kBT = 1).")
    par.add_argument("--lc", type=float, default=1.0, help="collision cell size (default 1.0, as in the scenes)")
    par.add_argument("--n", type=float, default=10.0, help="mean particles per cell (default 10)")
    par.add_argument("--dt", type=float, default=0.1, help="time step (default 0.1)")
    sc = sub.add_parser("scenes", help="list the shipped scenes", description="List, show or export the "
                        "shipped scenes.")
    sc.add_argument("--kind", choices=["box", "poiseuille", "constrained", "free"], default=None,
                    help="only scenes of this kind: box, poiseuille, constrained or free")
    sc.add_argument("--match", default=None, metavar="TEXT", help="only names containing this text")
    sc.add_argument("--show", default=None, metavar="NAME", help="print one scene as TOML")
    sc.add_argument("--export", default=None, metavar="DIR", help="write the (selected) scenes as TOML files")
    sub.add_parser("sweep", help="ensembles and sweeps (mpcflow sweep --help)", add_help=False)
    sub.add_parser("report", help="figures and tables from saved results (mpcflow report --help)",
                   add_help=False)
    sub.add_parser("reproduce", help="run a campaign: the sweeps of a set of figures (mpcflow reproduce --help)",
                   add_help=False)
    return parser, {"run": run, "params": par, "scenes": sc}


def _show_warning(message, category, filename, lineno, file=None, line=None):
    # one clean line, no source path
    print(f"mpcflow: warning: {message}", file=sys.stderr if file is None else file)


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        if argv and argv[0] in ("sweep", "report"):
            return _delegate(argv[0], argv[1:])
        if argv and argv[0] == "reproduce":
            return _delegate("campaign", argv[1:])
        parser, subs = _parser()
        if not argv:
            parser.print_help()
            return 0
        args, extra = parser.parse_known_args(argv)
        if extra:
            (subs.get(args.command) or parser).error(f"unrecognized arguments: {' '.join(extra)}")
        if args.command == "run":
            return _run(args, argv)
        if args.command == "scenes":
            return _scenes(args)
        return _params(args)
    except MpcflowError as e:
        print(f"mpcflow: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mpcflow: interrupted", file=sys.stderr)
        return 130
    except OSError as e:
        print(f"mpcflow: error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # no traceback for a command-line user; MPCFLOW_DEBUG=1 shows it
        if os.environ.get("MPCFLOW_DEBUG"):
            raise
        print(f"mpcflow: internal error: {type(e).__name__}: {e} (please report it; MPCFLOW_DEBUG=1 shows "
              "the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":
    sys.exit(main())
