"""lattice.resources.map_processes: the calls that share the machine's cores between
processes (the main job's models, the stability probes)."""

import math
import os

import pytest

from lattice.resources import map_processes


def test_last_call_runs_here_when_every_call_has_a_job_and_results_keep_their_order():
    seen = []
    pids = map_processes(os.getpid, [(), ()], 2, on_done=lambda i, v: seen.append(i))
    assert pids[1] == os.getpid()              # the last call: this process, its imports done
    assert pids[0] != os.getpid()              # the other: a fresh process
    assert sorted(seen) == [0, 1]


def test_more_calls_than_jobs_all_run_in_fresh_processes_in_order():
    out = map_processes(math.ldexp, [(1.0, k) for k in range(4)], 2)
    assert out == [1.0, 2.0, 4.0, 8.0]
    pids = map_processes(os.getpid, [(), (), ()], 2)
    assert os.getpid() not in pids


@pytest.mark.parametrize("calls", [[(-1.0,), (4.0,)], [(4.0,), (-1.0,)]], ids=["in a worker", "here"])
def test_an_error_in_a_call_is_raised_where_it_ran(calls):
    with pytest.raises(ValueError, match="math domain error"):
        map_processes(math.sqrt, calls, 2)


def test_a_worker_that_leaves_at_once_has_flushed_its_output(capfd):
    # the workers end with os._exit (no module teardown): what they printed, block-buffered
    # into a pipe or file, must have been flushed first
    map_processes(print, [("printed by a worker",), ("printed here",)], 2)
    out = capfd.readouterr().out
    assert "printed by a worker" in out and "printed here" in out
