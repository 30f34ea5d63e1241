"""The background worker shared by the node (frames) and local BA (keyframe windows)."""
import threading
import time

from epigraph_vo.worker import Worker, take_all, take_oldest


def wait_until(predicate, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        time.sleep(0.01)
    return predicate()


def test_every_item_in_order_with_take_oldest():
    seen = []
    w = Worker("t", seen.extend, take=take_oldest)
    for i in range(50):
        assert w.put(i)
    assert wait_until(lambda: len(seen) == 50)
    w.close()
    assert seen == list(range(50))


def test_a_bounded_queue_drops_the_stale_item_and_says_so():
    gate = threading.Event()
    seen = []
    w = Worker("t", lambda items: (gate.wait(5.0), seen.extend(items)), maxlen=1)
    w.put("first")  # taken at once; the worker then blocks on the gate
    assert wait_until(lambda: len(w._queue) == 0)
    assert w.put("stale") is True
    assert w.put("latest") is False  # 'stale' was pushed out
    gate.set()
    assert wait_until(lambda: seen == ["first", "latest"])
    w.close()


def test_take_all_batches_and_a_failing_item_does_not_stop_the_worker(caplog):
    batches = []

    def handle(items):
        if items == ["boom"]:
            raise RuntimeError("boom")
        batches.append(items)

    w = Worker("t", handle, take=take_all)
    w.put("boom")
    assert wait_until(lambda: "an item failed" in caplog.text)
    w.put("a")
    assert wait_until(lambda: batches and batches[-1][-1] == "a")
    w.close()
    assert not w._thread.is_alive()
