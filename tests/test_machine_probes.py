"""The machine measurements the benchmark prints next to the engine's speed (benches/throughput.py):
the triad bandwidth and the cores' integer throughput, called as the script calls them."""

import platform

import pytest

from mpcflow import _core
from mpcflow.errors import ParameterError


def test_triad_bandwidth_is_a_memory_rate():
    bw = _core.triad_bandwidth(elements=2_000_000, repeats=2, threads=1)
    # 48 MB of arrays: between a slow disk's rate and a register file's.
    assert 1e8 < bw < 1e12


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="the probe is x86-64 assembly")
@pytest.mark.parametrize("threads", [1, 2])
def test_core_probe_runs_its_loops(threads):
    # Short passes, many of them: the fastest of each loop is one that ran undisturbed.
    clock, per_cycle = _core.core_throughput(iterations=200_000, repeats=40, threads=threads)
    # A folded loop would give an absurd clock; independent adds overlap on any superscalar core
    # and 4 integer ports bound them by 3.56 a cycle (5 on the newest cores).
    assert 2e8 < clock < 1e10
    assert 1.2 < per_cycle < 5.0


@pytest.mark.parametrize("probe, name", [(_core.triad_bandwidth, "elements"), (_core.core_throughput, "iterations")])
def test_probes_refuse_an_empty_measurement(probe, name):
    with pytest.raises(ParameterError, match=name):
        probe(**{name: 0})


@pytest.mark.parametrize("probe", [_core.triad_bandwidth, _core.core_throughput])
@pytest.mark.parametrize("name", ["repeats", "threads"])
def test_probes_refuse_no_passes_and_no_threads(probe, name):
    # Zero passes has no best, and zero threads is no pool (None means every core): both by name.
    with pytest.raises(ParameterError, match=name):
        probe(**{name: 0})
