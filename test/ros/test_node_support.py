"""Tests of the nodes' process setup: malloc keeps what a replan freed, start-up objects frozen."""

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


#: A child's script: the replanner's process set-up; it prints how many objects the garbage
#: collector tracked before, how many it froze and how many it still walks.
FREEZE = """
import gc
from formation_planner_ros.ros.replanner import tune_process
before = len(gc.get_objects())
tune_process()
print(before, gc.get_freeze_count(), len(gc.get_objects()))
"""


def test_a_full_collection_does_not_walk_the_start_up_objects():
    """The modules' objects live as long as the process: a full collection skips them."""
    out = subprocess.run([sys.executable, '-c', FREEZE], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()
    before, frozen, walked = (int(v) for v in out)
    assert before > 20000           # numpy, scipy, rclpy and the package
    assert frozen >= 0.9 * before and walked < before // 20, (before, frozen, walked)
