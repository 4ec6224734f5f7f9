"""End-to-end throughput of the MPCD step next to LAMMPS `fix srd` and the machine's memory bandwidth,
all measured in the same run (these machines are shared and noisy: compare the ratios, not an old
figure). Issue 8's benchmark:

    python benches/throughput.py                    # box, channel, channel + sphere, LAMMPS, triad, ratios
    python benches/throughput.py [--scenes box channel channel-noghost] [--steps 20] [--threads 1 2]
    python benches/throughput.py --memory --scenes channel-sphere-0.3 --threads 2 --repeats 1
    python benches/throughput.py --no-lammps        # mpcflow only

LAMMPS (`pip install lammps mpich`, best in its own venv such as /tmp/lammpsenv; found as in
benches/lammps_srd.py) runs the pure SRD fluid of the box scene's size (cell 1, n = 10, λ = 0.1,
`atom_modify sort 10 1.0`) on as many MPI ranks as mpcflow has threads, interleaved with mpcflow's
repeats; when it is not installed the script says so and goes on.

Each repeat runs every thread count, scene and LAMMPS back to back (and measures the triad
bandwidth and the cores' integer throughput first: a virtual CPU that shares its physical core
with another guest's busy hyperthread gets about half the core's throughput, which slows
compute-bound code such as mpcflow's collision more than memory-bound code; the triad does not
show it). Besides best and median rates, every ratio (mpcflow / LAMMPS, 2 threads / 1
thread) is also given as the median of the ratios within each repeat: on a shared machine whose
speed drifts by ±15 % over minutes, the paired figure is the one to quote.

Scenes (MPC-AT+a, n = 10, Δt = 0.1, about 2.5·10⁶ particles, the paper's count):
  box       periodic box of 40 × 40 × 156 cells, lc = 1
  channel   the paper's channel: R = 25, L = 250, lc = 1.25, exact bounce-back, wall ghosts
  channel-noghost  the same without ghost particles
  channel-sphere-0.5, channel-sphere-0.3  the channel with a free sphere of a/R = 0.5 (0.3) at
            r = 0.2 R (0.4 R), moving with the local flow
Prints fluid particle-steps per second (best and median of repeats), the time per pass in ns per
particle-step, the STREAM-style triad bandwidth, the cores' clock and independent adds per cycle
(also repeat by repeat, next to the ratios to LAMMPS), the bytes per particle-step the step would
move at that bandwidth, and the ratios between scenes and thread counts (paired ratios with the
mean and its standard error over the repeats). The speed-up from 1 thread is also measured in one process, two
copies of each scene alternating in blocks of 4 steps (`--interleave-pairs`, default 12 pairs,
about 30 s per scene), and so is the sphere's cost over the bare channel on each thread count.
"""

import argparse
import json
import subprocess
import sys
import time

import mpcflow

import probes

SCENES = ("box", "channel", "channel-noghost", "channel-sphere-0.5", "channel-sphere-0.3")
DEFAULT_SCENES = ("box", "channel", "channel-sphere-0.3")


def build(scene, threads):
    if scene == "box":
        p = mpcflow.Params(lc=1.0, n=10, dt=0.1)
        return mpcflow.Fluid.periodic_box(p, box=(40.0, 40.0, 156.0), seed=1, threads=threads)
    p = mpcflow.Params(lc=1.25, n=10, dt=0.1)
    fl = mpcflow.Fluid.channel(p, radius=25.0, length=250.0, seed=1, body_force=1e-4,
                               ghosts=(scene != "channel-noghost"), threads=threads)
    if scene.startswith("channel-sphere-"):
        a_over_R = float(scene.rsplit("-", 1)[1])
        r = 0.2 if a_over_R >= 0.5 else 0.4
        fl.add_colloid(a_over_R * 25.0, position=(r * 25.0, 0.0, 125.0), mode="free")
        fl.set_colloid_motion((0.0, 0.0, 0.05))
    return fl


def measure(scene, steps, threads):
    fl = build(scene, threads)
    fl.step(3)  # the first steps sort a random initial order; time the steady state
    fl.reset_timings()
    t = time.perf_counter()
    fl.step(steps)
    wall = time.perf_counter() - t
    return fl.particle_count, wall, fl.timings()


def peak_memory(scene, steps=3):
    """Peak resident memory of a fresh process that builds `scene` and runs a few steps, in bytes
    and per fluid particle (the interpreter's own ~20 MB included)."""
    code = (
        "import json, resource, sys\n"
        f"sys.path.insert(0, {repr(__import__('os').path.dirname(__file__))})\n"
        "from throughput import build\n"
        f"fl = build({scene!r}, None)\n"
        f"fl.step({steps})\n"
        "print(json.dumps([fl.particle_count, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    n, rss = json.loads(out.stdout.strip().splitlines()[-1])
    return n, rss


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES), choices=SCENES)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3, help="report the best and median of this many runs")
    ap.add_argument("--no-lammps", action="store_true", help="do not run LAMMPS fix srd")
    ap.add_argument("--lammps-steps", type=int, default=50, help="timed LAMMPS steps per run (default 50)")
    ap.add_argument("--interleave-pairs", type=int, default=12,
                    help="pairs of 4-step blocks for the speed-up measured in one process (0: skip)")
    ap.add_argument("--memory", action="store_true",
                    help="also report the peak resident memory of each scene (a fresh process each)")
    args = ap.parse_args()
    if args.memory:
        base = subprocess.run([sys.executable, "-c", "import json, resource, mpcflow; print(resource.getrusage("
                               "resource.RUSAGE_SELF).ru_maxrss * 1024)"], capture_output=True, text=True, check=True)
        base = int(base.stdout.strip())
        print(f"peak RSS of the interpreter with mpcflow imported: {base / 1e6:.0f} MB")
        for scene in args.scenes:
            n, rss = peak_memory(scene)
            print(f"  {scene:18s} peak RSS {rss / 1e6:.0f} MB = {rss / n:.0f} B per fluid particle "
                  f"({(rss - base) / n:.0f} B without the interpreter; {n} particles)")
    lmp = None
    if not args.no_lammps:
        sys.path.insert(0, __import__("os").path.dirname(__file__))
        import lammps_srd

        try:
            lmp = lammps_srd.find_lammps(None, None)
            print(f"LAMMPS: {lmp.version} ({lmp.lmp})")
        except lammps_srd.NotInstalled as e:
            print(f"LAMMPS not installed ({e}); mpcflow only")
    # Repeats outermost: within a repeat every thread count, scene and LAMMPS run back to back, so
    # that the ratios (mpcflow / LAMMPS, 2 threads / 1 thread) can be taken within one repeat, where a
    # change of the shared machine's load hits both sides alike; the median over repeats of these
    # paired ratios is the figure to quote.
    results = {(t, scene): [] for t in args.threads for scene in args.scenes}
    lammps_runs = {t: [] for t in args.threads}
    bandwidth = {t: [] for t in args.threads}
    cores = {t: [] for t in args.threads}
    for _ in range(args.repeats):
        for t in args.threads:
            bandwidth[t].append(probes.triad_bandwidth(elements=25_000_000, repeats=5, threads=t))
            cores[t].append(probes.core_throughput(threads=t))
            for scene in args.scenes:
                results[(t, scene)].append(measure(scene, args.steps, t))
            if lmp is not None:
                import tempfile
                from pathlib import Path

                with tempfile.TemporaryDirectory() as tmp:
                    lammps_runs[t].append(lammps_srd.run_lammps(lmp, t, (40, 40, 156), 10, args.lammps_steps, 10,
                                                                Path(tmp), 3600.0))
    rate_of = lambda run: run[0] * args.steps / run[1]  # noqa: E731
    rates = {}
    lammps_rates = {}
    for t in args.threads:
        bws = sorted(bandwidth[t])
        bw = bws[len(bws) // 2]
        print(f"threads {t}: triad bandwidth {bw / 1e9:.1f} GB/s median of {len(bws)} "
              f"({bws[0] / 1e9:.1f}-{bws[-1] / 1e9:.1f}; f64 ceiling at ~200 B per particle-step: {bw / 200 / 1e6:.0f} M/s)")
        measured = [c for c in cores[t] if c is not None]
        if measured:
            clock = sorted(c[0] for c in measured)
            ipc = sorted(c[1] for c in measured)
            print(f"  cores: clock {clock[len(clock) // 2] / 1e9:.2f} GHz, {ipc[len(ipc) // 2]:.2f} independent adds "
                  f"per cycle median of {len(ipc)} ({ipc[0]:.2f}-{ipc[-1]:.2f}; 3.56 on a core of its own with 4 "
                  f"integer ports, about half that while the other hyperthread of a shared core is busy)")
        else:
            print("  cores: the integer probe runs on x86-64 only")
        if lammps_runs[t]:
            runs = sorted(lammps_runs[t], key=lambda r: r["loop"])
            r = runs[0]
            lammps_rates[t] = r["rate"]
            print(f"  {'LAMMPS fix srd':18s} {r['rate'] / 1e6:7.2f} M particle-steps/s best, "
                  f"{runs[len(runs) // 2]['rate'] / 1e6:.2f} median of {len(runs)} ({r['atoms']} particles, "
                  f"{r['steps']} steps, {t} MPI rank(s), {r['cpu_use']:.0f} % CPU use)")
        for scene in args.scenes:
            runs = sorted(results[(t, scene)], key=lambda r: r[1])
            n, wall, tim = runs[0]
            rate = rate_of(runs[0])
            median = rate_of(runs[len(runs) // 2])
            rates[(scene, t)] = rate
            keys = ("stream_and_bin", "sort", "collide") + (("colloid_stream", "colloid_collide")
                                                            if scene.startswith("channel-sphere") else ())
            per = {k: 1e9 * tim[k] / (n * tim["steps"]) for k in keys}
            share = ""
            if scene.startswith("channel-sphere"):
                total = tim["stream_and_bin"] + tim["sort"] + tim["collide"]
                share = f"; the sphere's own work {100 * (tim['colloid_stream'] + tim['colloid_collide']) / total:.1f} % of the step"
            print(f"  {scene:18s} {rate / 1e6:7.2f} M particle-steps/s best, {median / 1e6:.2f} median of "
                  f"{args.repeats} ({n} particles, {args.steps} steps); "
                  + ", ".join(f"{k} {v:.1f} ns" for k, v in per.items())
                  + f"; {bw / rate:.0f} B/particle-step at triad bandwidth" + share)

    def paired(xs, ys):
        """Median, mean with its standard error, and range of the per-repeat ratios xs[i] / ys[i]."""
        return spread(sorted(x / y for x, y in zip(xs, ys)), "paired repeats")

    for t, lr in lammps_rates.items():
        lammps_each = [r["rate"] for r in lammps_runs[t]]
        for scene in args.scenes:
            if (scene, t) in rates:
                mine = [rate_of(r) for r in results[(t, scene)]]
                print(f"ratio mpcflow {scene} / LAMMPS fix srd ({t} thread(s) / rank(s)): "
                      f"{rates[(scene, t)] / lr:.2f} best / best; {paired(mine, lammps_each)}")
        # Repeat by repeat, the ratios next to the cores' adds per cycle measured just before: on a
        # guest whose cores are shared with other guests' hyperthreads the ratio follows the share.
        measured = cores[t]
        if all(c is not None for c in measured):
            for k, c in enumerate(measured):
                mine = ", ".join(f"{scene} {rate_of(results[(t, scene)][k]) / lammps_each[k]:.2f}"
                                 for scene in args.scenes)
                print(f"  repeat {k + 1}, {t} thread(s): {c[1]:.2f} adds per cycle; ratio to LAMMPS {mine}")
        if t != 1 and 1 in lammps_rates:
            one = [r["rate"] for r in lammps_runs[1]]
            print(f"LAMMPS speed-up {t} ranks / 1 rank: {lr / lammps_rates[1]:.2f} best / best; {paired(lammps_each, one)}")
    for (scene, t), r in rates.items():
        if t != 1 and (scene, 1) in rates:
            mine = [rate_of(x) for x in results[(t, scene)]]
            one = [rate_of(x) for x in results[(1, scene)]]
            print(f"speed-up {scene} {t} threads / 1 thread: {r / rates[(scene, 1)]:.2f} best / best; {paired(mine, one)}")
        # The sphere scenes over the bare channel, every scene over the box.
        bases = (("channel",) if scene.startswith("channel-sphere") else ()) + (("box",) if scene != "box" else ())
        for base in (b for b in bases if (b, t) in rates):
            # Time per particle-step of the scene over the base scene's, per repeat (the scenes of
            # a repeat run seconds apart) and from the best runs.
            mine = [rate_of(x) for x in results[(t, scene)]]
            theirs = [rate_of(x) for x in results[(t, base)]]
            print(f"cost of {scene} over {base} ({t} threads): {100 * (rates[(base, t)] / r - 1):+.1f} % best / best; "
                  f"time ratio {paired(theirs, mine)}")
    if args.interleave_pairs > 0 and 1 in args.threads:
        for t in (t for t in args.threads if t != 1):
            for scene in args.scenes:
                r = interleaved_ratios((scene, 1), (scene, t), args.interleave_pairs)
                print(f"speed-up {scene} {t} threads / 1 thread, interleaved in one process: {spread(r, 'block pairs')}")
    if args.interleave_pairs > 0 and "channel" in args.scenes:
        for t in args.threads:
            for scene in (s for s in args.scenes if s.startswith("channel-sphere")):
                r = interleaved_ratios((scene, t), ("channel", t), args.interleave_pairs)
                print(f"cost of {scene} over channel ({t} threads), time per particle-step interleaved in one "
                      f"process: {spread(r, 'block pairs')}")


def spread(ratios, what):
    """The median, the mean with its standard error and the range of a list of ratios."""
    r = sorted(ratios)
    n = len(r)
    mean = sum(r) / n
    se = (sum((x - mean) ** 2 for x in r) / (n - 1) / n) ** 0.5 if n > 1 else float("nan")
    return f"{r[n // 2]:.2f} median of {n} {what}, mean {mean:.3f} ± {se:.3f} ({r[0]:.2f}-{r[-1]:.2f})"


def interleaved_ratios(a, b, pairs, block=4):
    """Per-pair ratios of the time per particle-step of `block` steps of a = (scene, threads) to
    that of b: both in one process, their blocks alternating A B B A ... . Blocks of 4 steps (one
    permutation cycle) of about a second each follow the shared machine's drifts more closely than
    whole runs do. With the same scene on 1 and on more threads, the ratio is the speed-up."""
    fa, fb = build(*a), build(*b)
    fa.step(block)
    fb.step(block)
    ratios = []
    for k in range(pairs):
        per = {}
        for f in ((fa, fb) if k % 2 == 0 else (fb, fa)):
            t = time.perf_counter()
            f.step(block)
            per[f is fa] = (time.perf_counter() - t) / f.particle_count
        ratios.append(per[True] / per[False])
    return ratios


if __name__ == "__main__":
    main()
