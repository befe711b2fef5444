"""Two runs taking turns window by window (services/assemble/baton.py, the paired overhead
benchmark): strictly alternating, "a" first, each window's time written down, and the run left
when the other ends goes on alone."""
import os
import threading
import types

import pytest

from services.assemble.baton import Baton, chain, from_env


def _fake_run():
    return types.SimpleNamespace(step_windows=[])


def test_two_runs_alternate_and_the_survivor_goes_on(tmp_path):
    for f in ("a2b", "b2a"):
        os.mkfifo(tmp_path / f)
    order, lock = [], threading.Lock()

    def play(role, windows):
        baton, run = Baton(str(tmp_path), role), _fake_run()
        baton(run)  # the first timed step: b waits here for a's first window
        for i in range(windows):
            with lock:
                order.append((role, i))
            run.step_windows.append(float(i + 1))
            baton(run)
            baton(run)  # a step within the next window: no hand-over
        baton.close()

    threads = [threading.Thread(target=play, args=("a", 3), daemon=True),
               threading.Thread(target=play, args=("b", 5), daemon=True)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert not any(t.is_alive() for t in threads)
    assert order == [("a", 0), ("b", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2), ("b", 3), ("b", 4)]
    assert (tmp_path / "a.windows").read_text().split() == ["1.0", "2.0", "3.0"]
    assert len((tmp_path / "b.windows").read_text().split()) == 5


def test_from_env_and_chain(monkeypatch, tmp_path):
    monkeypatch.delenv("DITCH_BENCH_BATON", raising=False)
    assert from_env() is None
    monkeypatch.setenv("DITCH_BENCH_BATON", f"{tmp_path},c")
    with pytest.raises(ValueError, match="role must be a or b"):
        from_env()
    seen = []
    assert chain(None, None) is None
    one = seen.append
    assert chain(None, one) is one
    chain(one, lambda r: seen.append(r * 2))(3)
    assert seen == [3, 6]
