"""Where work runs: the in-process task pool's order, a pool's errors, one error for an unreachable scheduler."""

import pytest

from groundmap import _parallel
from groundmap._parallel import scheduler_client, task_pool
from groundmap.errors import UserError


def test_pipelined_pool_locates_a_group_only_after_its_map_is_built():
    """One in-process worker runs the tasks in submission order, one per first_done."""
    order = []
    with task_pool(1, None) as pool:
        first = pool.submit(order.append, "build")
        second = pool.submit(order.append, "locate")
        assert order == []                       # nothing runs before it is waited for
        assert pool.first_done([first, second]) == {first}
        assert order == ["build"]
        assert pool.first_done([second]) == {second}
    assert order == ["build", "locate"]


def test_a_failing_task_reports_its_error_from_the_pool():
    with task_pool(2, None) as pool:
        future = pool.submit(int, "not a number")
        (done,) = pool.first_done([future])
        with pytest.raises(ValueError, match="not a number"):
            done.result()


def test_an_unreachable_scheduler_is_one_line_naming_the_address(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(_parallel, "SCHEDULER_TIMEOUT", "0.5s")     # nothing listens there: no need to wait long
    with pytest.raises(UserError, match=r"^--scheduler tcp://127.0.0.1:9: cannot connect") as caught:
        with scheduler_client("tcp://127.0.0.1:9"):
            pass
    assert "\n" not in str(caught.value)


def test_limit_threads_caps_opencv_and_the_large_ffts_alike():
    import cv2

    before = cv2.getNumThreads(), _parallel.fft_threads()
    try:
        _parallel.limit_threads(1)
        assert cv2.getNumThreads() == 1 and _parallel.fft_threads() == 1 and _parallel.thread_budget() == 1
    finally:
        cv2.setNumThreads(before[0])
        _parallel.set_fft_threads(before[1])
