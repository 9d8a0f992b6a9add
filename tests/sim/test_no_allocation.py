"""No allocation per sample in the compiled loop (counts, deterministic; no timing).

numba's allocator statistics (NUMBA_NRT_STATS=1, so in a child process) and tracemalloc, for a
short and a longer run through run_native: the counts must not grow with the run's length.
"""
from __future__ import annotations

from pidac.bench import bench_alloc


def test_loop_allocates_nothing_per_sample():
    c = bench_alloc.counts_in_child((20, 1500))
    short, long_ = c[20], c[1500]
    assert short["samples"] == 20 and long_["samples"] == 1500
    assert long_["nrt_alloc"] == short["nrt_alloc"]          # nothing per sample
    assert long_["nrt_alloc"] == long_["nrt_free"]            # and nothing leaked
    assert long_["tracemalloc_peak_bytes"] == short["tracemalloc_peak_bytes"]
