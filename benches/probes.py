"""The machine measurements the benchmarks print next to the engine's speed: the triad bandwidth
and the cores' integer throughput. They are the `probe` binary of crates/mpcflow-lab (not part of
the package): built here once with cargo, then run as a process per measurement."""

import json
import os
import subprocess
from functools import lru_cache
from typing import Optional, Tuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@lru_cache(maxsize=None)
def _binary() -> str:
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "mpcflow-lab", "--bin", "probe"],
                   cwd=ROOT, check=True)
    return os.path.join(ROOT, "target", "release", "probe")


def _probe(*args) -> dict:
    out = subprocess.run([_binary(), *map(str, args)], capture_output=True, text=True)
    if out.returncode != 0:
        raise ValueError(out.stderr.strip())
    return json.loads(out.stdout)


def triad_bandwidth(elements: int = 25_000_000, repeats: int = 5, threads: int = 1) -> float:
    """STREAM-style triad in bytes/s on `threads` threads, best of `repeats` passes."""
    return _probe("triad", elements, repeats, threads)["bytes_per_second"]


def core_throughput(iterations: int = 20_000_000, repeats: int = 5,
                    threads: int = 1) -> Optional[Tuple[float, float]]:
    """(clock_hz, adds_per_cycle) of `threads` threads at once; None off x86-64."""
    r = _probe("cores", iterations, repeats, threads)
    return None if r["clock_hz"] is None else (r["clock_hz"], r["adds_per_cycle"])
