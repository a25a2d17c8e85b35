"""Tests of the nodes' process setup: malloc keeps what a replan freed for the next one."""

import subprocess
import sys

import pytest

#: A child's script: a replan's temporary arrays twice; it prints whether the setting
#: took and how many pages the second round faulted in.
ROUNDS = """
import resource, sys
import numpy as np
from formation_planner_ros.ros.node_support import keep_freed_memory
ok = keep_freed_memory() if sys.argv[1] == 'keep' else None


def replan_arrays():
    arrays = [np.ones(200_000) for _ in range(40)]      # 40 x 1.6 MB, then freed
    return sum(float(a[-1]) for a in arrays)


replan_arrays()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
replan_arrays()
print(ok, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _second_round_faults(mode: str):
    out = subprocess.run([sys.executable, '-c', ROUNDS, mode], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()
    return out[0], int(out[1])


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='glibc malloc')
def test_freed_arrays_are_kept_for_the_next_replan():
    kept, faults = _second_round_faults('keep')
    assert kept == 'True'
    pages = 40 * 200_000 * 8 // 4096
    assert faults < pages // 20, f'{faults} page faults for {pages} pages used again'
    _, default_faults = _second_round_faults('default')
    assert default_faults > pages // 2     # what the setting saves: glibc hands them back
