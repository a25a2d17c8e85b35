"""The planner's memo: last values by key, least recently used out first."""

from concurrent.futures import ThreadPoolExecutor

from formation_planner_ros.core.memo import Memo


def test_the_memo_keeps_the_last_values_and_drops_the_least_recently_used():
    memo = Memo(2)
    memo.put('a', 1)
    memo.put('b', None)
    assert memo.get('b') == (True, None)          # a stored None is found
    assert memo.get('a') == (True, 1)             # 'a' used last: 'b' goes first
    memo.put('c', 3)
    assert memo.get('b') == (False, None)
    assert memo.get('a') == (True, 1) and memo.get('c') == (True, 3)


def test_the_memo_is_shared_between_threads():
    memo = Memo(50)
    with ThreadPoolExecutor(4) as pool:
        list(pool.map(lambda k: memo.put(k % 60, k % 60), range(2000)))
    found = [k for k in range(60) if memo.get(k)[0]]
    assert len(found) == 50 and all(memo.get(k)[1] == k for k in found)
