"""tpc.run.worker_events: a worker's observer events, recorded to be replayed in the parent in
order and forwarded live, numbered, through the pool's progress pipe."""

from __future__ import annotations

import pickle

import numpy as np

from tpc.model.observe import Fanout, Observer
from tpc.run.pool import LocalPool
from tpc.run.worker_events import Forward, Recorded, sent_live, worker_observers


class Collect(Observer):
    def __init__(self):
        self.seen = []

    def stage_started(self, stage, info):
        self.seen.append(("stage_started", stage, info))

    def iteration(self, stage, record, q, p):
        self.seen.append(("iteration", stage, record, None if q is None else q.tolist(),
                          None if p is None else p.tolist()))

    def stage_finished(self, stage, outcome, info):
        self.seen.append(("stage_finished", stage, outcome, info))


def _events(obs: Observer, q: np.ndarray) -> None:
    """A small stage: its start, two iterations (one without powers) and its end."""
    obs.stage_started("flight", {"slots": 3})
    obs.iteration("flight", "record 1", q, np.ones((2, 3)))
    q += 1.0  # the caller moves on with its arrays
    obs.iteration("fpp/m=3", "record 2", q, None)
    obs.stage_finished("flight", "converged", {"iterations": 2})


def test_recorded_events_replay_in_order_as_they_were_seen():
    q = np.zeros((3, 2, 3))
    rec, direct = Recorded(), Collect()
    _events(rec, q.copy())
    _events(direct, q.copy())
    again = pickle.loads(pickle.dumps(rec.events))  # they cross the process boundary
    replayed = Collect()
    for event, args in again:
        replayed.replay(event, args, shown_live=False)
    assert replayed.seen == direct.seen and len(replayed.seen) == 4
    assert replayed.seen[1][3] == np.zeros((3, 2, 3)).tolist()  # a copy, not the array moved afterwards


def test_forwarded_events_are_numbered_and_carry_no_arrays():
    sent = []
    fwd = Forward(sent.append, index=3)
    fwd.seq = 10
    _events(fwd, np.zeros((3, 2, 3)))
    assert [item[:3] for item in sent] == [(3, 10, "stage_started"), (3, 11, "iteration"), (3, 12, "iteration"),
                                           (3, 13, "stage_finished")]
    assert sent[1][3] == ("flight", "record 1", None, None) and sent[3][3] == ("flight", "converged",
                                                                             {"iterations": 2})


def test_worker_observers_record_and_forward_as_asked():
    sent = []
    rec, obs = worker_observers(2, True, sent.append, seq=5)
    assert isinstance(rec, Recorded) and isinstance(obs, Fanout)
    _events(obs, np.zeros((3, 2, 3)))
    assert len(rec.events) == 4 and [s[1] for s in sent] == [5, 6, 7, 8] and {s[0] for s in sent} == {2}
    assert sent_live(obs, 5) == 9
    plain, same = worker_observers(0, False, None)  # not in a worker, nothing to record: a no-op observer
    assert same is plain and type(plain) is Observer and sent_live(plain, 4) == 4


def _worker(index: int) -> int:
    """In a pool worker: the progress pipe is the sink; every event is forwarded and recorded."""
    rec, obs = worker_observers(index, True, None)
    _events(obs, np.zeros((3, 2, 3)))
    return len(rec.events)


def test_in_a_pool_worker_the_events_reach_the_parent_live():
    got = []
    with LocalPool(2, progress=True) as pool:
        assert pool.map(_worker, [0, 1], on_progress=got.append) == [4, 4]
    for index in (0, 1):
        mine = sorted(item for item in got if item[0] == index)
        assert [item[1:3] for item in mine] == [(0, "stage_started"), (1, "iteration"), (2, "iteration"),
                                                (3, "stage_finished")]
