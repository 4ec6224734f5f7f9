"""LAMMPS `fix srd` (pure SRD fluid) throughput on 1 and 2 MPI ranks, with the STREAM-style triad
bandwidth and, optionally, mpcflow's periodic box of the same size measured in the same run (issue 8).

    python benches/lammps_srd.py                              # 40 x 40 x 156 cells, n = 10: 2 496 000 particles
    python benches/lammps_srd.py --box 20 20 62 --steps 200   # 248 000 particles, a quick check
    python benches/lammps_srd.py --mpcflow                    # also mpcflow's box, and the ratio mpcflow/LAMMPS
    python benches/lammps_srd.py --lmp /path/to/lmp --mpiexec /path/to/mpiexec

LAMMPS comes from PyPI, best in its own virtualenv so that the project's environment stays as it is:

    python3 -m venv /tmp/lammpsenv && /tmp/lammpsenv/bin/pip install lammps mpich

The wheel puts the real executable at site-packages/lammps/lmp and a Python wrapper at <venv>/bin/lmp;
mpich puts libmpi.so.12 in <venv>/lib and mpiexec (hydra) in <venv>/bin. The executable needs <venv>/lib
on LD_LIBRARY_PATH. This script finds the executable from --lmp, from `lmp` on PATH, from the current
Python's `lammps` package, or from /tmp/lammpsenv (in that order; a wrapper script is followed to the
real binary), sets LD_LIBRARY_PATH itself, and runs `mpiexec -n RANKS lmp -in ...` with the mpiexec of
the same mpich install (or --mpiexec). When no LAMMPS is found it prints "LAMMPS not installed" with
the reason and exits 0.

The LAMMPS scene: a periodic box of X x Y x Z SRD cells of size 1 (hgrid = 1), n particles per cell
placed uniformly at random, m = 1, kBT = 1, Δt = 0.1 (mean free path λ = Δt sqrt(kBT/m) = 0.1),
`atom_modify sort 10 1.0`. Pure SRD without colloids is run as in LAMMPS's own examples/srd/in.srd.pure:
groupbig-ID NULL (fix_srd.cpp: "NULL" sets bigexist = 0), the SRD rotation every step (N = 1). Because
λ < 0.6 hgrid, random grid shifting is required (`shift yes`). `rescale no`, as fix srd's doc page
advises for a pure SRD system without thermostat (no velocity capping, temperature conserved). No pair
style: there are no ghost atoms; fix srd advects the particles itself (the "no time integration"
warning of LAMMPS is expected) and asks for a re-neighbouring (atom migration) every step.

Rates are particle-steps per second from LAMMPS's "Loop time" of the timed run (a short warm-up run
first, so set-up is not counted). The machine may be shared: the script also prints LAMMPS's "% CPU
use" and a CPU-time rate (particle-steps per CPU-second per rank), and the triad bandwidth before and
after; compare ratios measured in one run rather than figures from different runs.

Note that the two codes do not run the same collision rule: LAMMPS's SRD rotates relative velocities
(no random numbers per particle), mpcflow's default is MPC-AT+a (three Gaussians per particle plus an
angular-momentum correction per cell), which is the scene issue 8 compares against.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

DEFAULT_BOX = (40, 40, 156)  # mpcflow's box scene in benches/throughput.py
FALLBACK_VENVS = ("/tmp/lammpsenv",)


# ----------------------------------------------------------------------------------------------
# finding LAMMPS


class NotInstalled(Exception):
    pass


@dataclass
class Lammps:
    lmp: Path  # the real executable (ELF), not the Python wrapper
    mpiexec: Optional[Path]
    env: Dict[str, str]
    version: str


def _is_script(path: Path) -> Optional[str]:
    """The interpreter of a '#!' script, or None for a binary."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(256)
    except OSError:
        return None
    if not head.startswith(b"#!"):
        return None
    return head[2:].split(b"\n", 1)[0].decode(errors="replace").strip().split()[0]


def _lammps_pkg_dir(python: Optional[str]) -> Optional[Path]:
    """site-packages/lammps of the given interpreter (None: this one), if it has the package."""
    if python is None:
        import importlib.util

        spec = importlib.util.find_spec("lammps")
        if spec is None or not spec.submodule_search_locations:
            return None
        return Path(list(spec.submodule_search_locations)[0])
    try:
        out = subprocess.run([python, "-c", "import importlib.util as u; s = u.find_spec('lammps'); "
                              "print(list(s.submodule_search_locations)[0] if s else '')"],
                             capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    p = out.stdout.strip()
    return Path(p) if out.returncode == 0 and p else None


def _real_binary(path: Path) -> Path:
    """Follow the PyPI wrapper script (<venv>/bin/lmp) to site-packages/lammps/lmp."""
    path = path.resolve()
    interp = _is_script(path)
    if interp is None:
        return path
    pkg = _lammps_pkg_dir(interp)
    if pkg is None or not (pkg / "lmp").is_file():
        raise NotInstalled(f"{path} is a script for {interp}, whose Python has no lammps package with an lmp binary")
    return (pkg / "lmp").resolve()


def _mpi_lib_dirs(binary: Path) -> List[Path]:
    """Directories holding libmpi.so*: the venv lib dir above site-packages, the mpich package's own."""
    found = []
    for anc in binary.parents:
        for cand in (anc / "lib", anc):
            if cand.is_dir() and any(cand.glob("libmpi.so*")) and cand not in found:
                found.append(cand)
        if anc.name == "site-packages":
            for cand in anc.glob("mpich*/lib"):
                if any(cand.glob("libmpi.so*")) and cand not in found:
                    found.append(cand)
    return found


def _mpiexec_near(binary: Path, libdirs: List[Path]) -> Optional[Path]:
    for d in libdirs:
        for cand in (d.parent / "bin" / "mpiexec", d / "mpiexec"):
            if cand.is_file() and os.access(cand, os.X_OK):
                return cand
    return None


def find_lammps(lmp_arg: Optional[str], mpiexec_arg: Optional[str]) -> Lammps:
    reasons = []
    candidates: List[Path] = []
    if lmp_arg:
        p = Path(lmp_arg)
        if not p.is_file():
            raise NotInstalled(f"--lmp {lmp_arg}: no such file")
        candidates.append(p)
    else:
        on_path = shutil.which("lmp")
        if on_path:
            candidates.append(Path(on_path))
        pkg = _lammps_pkg_dir(None)
        if pkg is not None and (pkg / "lmp").is_file():
            candidates.append(pkg / "lmp")
        for venv in FALLBACK_VENVS:
            candidates.append(Path(venv) / "bin" / "lmp")
    for cand in candidates:
        if not cand.is_file():
            reasons.append(f"{cand}: not there")
            continue
        try:
            binary = _real_binary(cand)
        except NotInstalled as e:
            reasons.append(str(e))
            continue
        libdirs = _mpi_lib_dirs(binary)
        env = dict(os.environ)
        env["LD_LIBRARY_PATH"] = ":".join([str(d) for d in libdirs]
                                          + ([env["LD_LIBRARY_PATH"]] if env.get("LD_LIBRARY_PATH") else []))
        env["OMP_NUM_THREADS"] = "1"  # one thread per MPI rank: ranks are the parallelism measured
        try:
            out = subprocess.run([str(binary), "-h"], capture_output=True, text=True, env=env, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as e:
            reasons.append(f"{binary}: does not run ({e})")
            continue
        if out.returncode != 0 or "Large-scale Atomic/Molecular" not in out.stdout:
            reasons.append(f"{binary}: does not run (exit {out.returncode}: {(out.stderr or out.stdout).strip()[:200]})")
            continue
        if not re.search(r"(?<!\S)srd(?!\S)", out.stdout):
            reasons.append(f"{binary}: built without the SRD package")
            continue
        m = re.search(r"Large-scale Atomic/Molecular Massively Parallel Simulator - (.+)", out.stdout)
        version = m.group(1).strip() if m else "unknown version"
        if mpiexec_arg:
            mpiexec = Path(mpiexec_arg)
            if not mpiexec.is_file():
                raise NotInstalled(f"--mpiexec {mpiexec_arg}: no such file")
        else:
            mpiexec = _mpiexec_near(binary, libdirs)
            if mpiexec is None and shutil.which("mpiexec"):
                mpiexec = Path(shutil.which("mpiexec"))
        return Lammps(binary, mpiexec, env, version)
    raise NotInstalled("; ".join(reasons) or "no lmp found")


# ----------------------------------------------------------------------------------------------
# the LAMMPS run


def lammps_input(box, n, steps, warmup, seed=4711) -> str:
    nx, ny, nz = box
    count = n * nx * ny * nz
    return f"""# pure SRD fluid, written by benches/lammps_srd.py: cell 1, n = {n}, m = 1, kBT = 1, dt = 0.1 (lambda = 0.1)
units           lj
atom_style      atomic
dimension       3
boundary        p p p
atom_modify     sort 10 1.0
region          box block 0 {nx} 0 {ny} 0 {nz}
create_box      1 box
create_atoms    1 random {count} {seed} NULL
mass            1 1.0
velocity        all create 1.0 {seed + 1} loop geom dist gaussian mom yes
neighbor        0.3 bin
neigh_modify    delay 0 every 1 check yes
timestep        0.1
# groupbig-ID NULL: no big particles (as examples/srd/in.srd.pure); rotation every step;
# Tsrd = 1, hgrid = 1; lambda = 0.1 < 0.6 hgrid needs grid shifting
fix             srd all srd 1 NULL 1.0 1.0 {seed + 2} shift yes {seed + 3} rescale no
thermo_style    custom step temp f_srd[7] f_srd[9] f_srd[12]
thermo          {max(steps, 1)}
run             {warmup}
run             {steps}
"""


_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_CPU = re.compile(r"([0-9.]+)% CPU use with (\d+) MPI tasks")
_MEM = re.compile(r"Per MPI rank memory allocation \(min/avg/max\) = ([0-9.]+) \| ([0-9.]+) \| ([0-9.]+) Mbytes")


def run_lammps(lmp: Lammps, ranks, box, n, steps, warmup, workdir: Path, timeout: float) -> dict:
    workdir.mkdir(parents=True, exist_ok=True)
    inp = workdir / "in.srd"
    log = workdir / f"log.{ranks}.lammps"
    inp.write_text(lammps_input(box, n, steps, warmup))
    cmd = [str(lmp.lmp), "-in", str(inp), "-log", str(log), "-screen", "none", "-nocite"]
    if ranks > 1 or lmp.mpiexec is not None:
        if lmp.mpiexec is None:
            raise RuntimeError("no mpiexec found for a run on more than one rank (give --mpiexec)")
        cmd = [str(lmp.mpiexec), "-n", str(ranks)] + cmd
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=lmp.env, cwd=workdir, timeout=timeout)
    wall = time.perf_counter() - t0
    text = log.read_text() if log.exists() else ""
    loops = _LOOP.findall(text)
    if proc.returncode != 0 or len(loops) < 2:
        tail = "\n".join((text or proc.stdout + proc.stderr).strip().splitlines()[-15:])
        raise RuntimeError(f"LAMMPS failed (exit {proc.returncode}): {' '.join(cmd)}\n{tail}")
    loop, procs, nsteps, atoms = loops[-1]
    loop, procs, nsteps, atoms = float(loop), int(procs), int(nsteps), int(atoms)
    cpu = _CPU.findall(text)
    mem = _MEM.findall(text)
    cpu_use = float(cpu[-1][0]) if cpu else float("nan")
    rate = atoms * nsteps / loop
    return {
        "ranks": procs, "atoms": atoms, "steps": nsteps, "loop": loop, "rate": rate,
        "cpu_use": cpu_use,
        # particle-steps per CPU-second of one rank, times the ranks: what the run would do uncontended
        # if the only loss were lost CPU time (memory bandwidth shared with other jobs is not in it)
        "cpu_rate": rate * 100.0 / cpu_use if cpu_use == cpu_use and cpu_use > 0 else float("nan"),
        "mem_mb": float(mem[-1][2]) if mem else float("nan"),
        "wall": wall,
    }


# ----------------------------------------------------------------------------------------------
# mpcflow and the triad


def triad(threads) -> Optional[float]:
    import probes

    return probes.triad_bandwidth(elements=25_000_000, repeats=5, threads=threads or 1)


def run_mpcflow(box, n, steps, threads) -> dict:
    import mpcflow

    p = mpcflow.Params(lc=1.0, n=n, dt=0.1)
    fl = mpcflow.Fluid.periodic_box(p, box=tuple(float(b) for b in box), seed=1, threads=threads)
    fl.step(3)  # the first steps sort the random initial order (as benches/throughput.py)
    c0, t0 = time.process_time(), time.perf_counter()
    fl.step(steps)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    rate = fl.particle_count * steps / wall
    cpu_use = 100.0 * cpu / (wall * threads)
    return {"threads": threads, "atoms": fl.particle_count, "steps": steps, "loop": wall, "rate": rate,
            "cpu_use": cpu_use, "cpu_rate": rate * 100.0 / cpu_use if cpu_use > 0 else float("nan")}


def best(runs: List[dict]) -> dict:
    out = dict(min(runs, key=lambda r: r["loop"]))
    out["median_rate"] = statistics.median(r["rate"] for r in runs)
    return out


# ----------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--box", type=int, nargs=3, default=list(DEFAULT_BOX), metavar=("X", "Y", "Z"),
                    help="cells per side (cell size 1); default %(default)s, mpcflow's box scene")
    ap.add_argument("--n", type=int, default=10, help="particles per cell (default 10)")
    ap.add_argument("--steps", type=int, default=100, help="timed steps per run (default 100)")
    ap.add_argument("--warmup", type=int, default=10, help="untimed LAMMPS steps before (default 10)")
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2], help="MPI ranks (default 1 2)")
    ap.add_argument("--repeats", type=int, default=1, help="runs per configuration; best and median")
    ap.add_argument("--mpcflow", action="store_true",
                    help="also run mpcflow's periodic box of the same size (threads = ranks) and print ratios")
    ap.add_argument("--lmp", help="LAMMPS executable (the PyPI wrapper script is followed to the binary)")
    ap.add_argument("--mpiexec", help="mpiexec of the MPI LAMMPS was built with")
    ap.add_argument("--keep", help="write the LAMMPS input and logs to this directory (default: a temp dir)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per LAMMPS run")
    args = ap.parse_args(argv)

    box, n = tuple(args.box), args.n
    count = n * box[0] * box[1] * box[2]
    threads = sorted(set(args.ranks))
    print(f"scene: periodic box {box[0]} x {box[1]} x {box[2]} cells of size 1, n = {n}: {count} particles, "
          f"dt = 0.1, kBT = 1, m = 1 (lambda = 0.1); {args.steps} timed steps; {os.cpu_count()} CPUs, "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")

    bw_before = {t: triad(t) for t in threads}
    for t, bw in bw_before.items():
        print(f"triad bandwidth, {t} thread(s): " + (f"{bw / 1e9:.1f} GB/s" if bw else "n/a (mpcflow not importable)"))

    lam: Dict[int, dict] = {}
    try:
        lmp = find_lammps(args.lmp, args.mpiexec)
    except NotInstalled as e:
        lmp = None
        print(f"LAMMPS not installed: {e}")
        print("  (install: python3 -m venv /tmp/lammpsenv && /tmp/lammpsenv/bin/pip install lammps mpich)")
    if lmp is not None:
        print(f"LAMMPS {lmp.version}: {lmp.lmp}\n  mpiexec {lmp.mpiexec}; "
              f"LD_LIBRARY_PATH={lmp.env['LD_LIBRARY_PATH']}; OMP_NUM_THREADS=1")
        tmp = None
        if args.keep:
            workdir = Path(args.keep)
        else:
            tmp = tempfile.TemporaryDirectory(prefix="lammps_srd_")
            workdir = Path(tmp.name)
        try:
            for r in args.ranks:
                runs = [run_lammps(lmp, r, box, n, args.steps, args.warmup, workdir, args.timeout)
                        for _ in range(args.repeats)]
                res = lam[r] = best(runs)
                print(f"  LAMMPS fix srd, {r} rank(s): {res['rate'] / 1e6:7.2f} M particle-steps/s best"
                      f" ({res['median_rate'] / 1e6:.2f} median of {args.repeats}); loop time {res['loop']:.2f} s"
                      f" for {res['steps']} steps, {res['atoms']} particles; {res['cpu_use']:.0f}% CPU use"
                      f" -> {res['cpu_rate'] / 1e6:.2f} M per CPU-time; {res['mem_mb']:.0f} MB per rank")
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            print(f"  LAMMPS run failed: {e}")
        finally:
            if tmp is not None:
                tmp.cleanup()
        if 1 in lam:
            for r, res in lam.items():
                if r != 1:
                    print(f"  LAMMPS speed-up {r} ranks / 1 rank: {res['rate'] / lam[1]['rate']:.2f}")

    mpc: Dict[int, dict] = {}
    if args.mpcflow:
        for t in threads:
            res = mpc[t] = best([run_mpcflow(box, n, args.steps, t) for _ in range(args.repeats)])
            print(f"  mpcflow box (MPC-AT+a), {t} thread(s): {res['rate'] / 1e6:7.2f} M particle-steps/s best"
                  f" ({res['median_rate'] / 1e6:.2f} median of {args.repeats}); {res['loop']:.2f} s for"
                  f" {res['steps']} steps, {res['atoms']} particles; {res['cpu_use']:.0f}% CPU use"
                  f" -> {res['cpu_rate'] / 1e6:.2f} M per CPU-time")
        for t in threads:
            if t in lam:
                print(f"ratio mpcflow ({t} threads) / LAMMPS ({t} ranks): {mpc[t]['rate'] / lam[t]['rate']:.2f}"
                      f" wall, {mpc[t]['cpu_rate'] / lam[t]['cpu_rate']:.2f} per CPU-time")
        if lmp is None:
            print("ratio mpcflow / LAMMPS: n/a (LAMMPS not installed)")

    bw_after = {t: triad(t) for t in threads}
    for t, bw in bw_after.items():
        if bw:
            print(f"triad bandwidth after, {t} thread(s): {bw / 1e9:.1f} GB/s")
    for r, res in lam.items():
        bw = bw_before.get(r) or bw_after.get(r)
        if bw:
            print(f"  LAMMPS {r} rank(s): {bw / res['rate']:.0f} B per particle-step at the {r}-thread triad bandwidth")
    return 0


if __name__ == "__main__":
    sys.exit(main())
