"""Observer events of work done in worker processes (:class:`tpc.run.pool.LocalPool`): recorded in
the worker, to be replayed in the parent in a fixed order (:meth:`tpc.model.observe.Observer.replay`),
and forwarded live as they happen (the pool's progress pipe). Used by the joint scheme's hover
candidates (:mod:`tpc.schemes.joint`)."""

from __future__ import annotations

import numpy as np

from tpc.model.observe import Fanout, Observer
from tpc.run.pool import progress_sink


class Recorded(Observer):
    """Buffers every observer event (picklable), to be replayed in the parent process in order
    (:meth:`tpc.model.observe.Observer.replay`)."""

    def __init__(self) -> None:
        self.events: list[tuple[str, tuple]] = []

    def stage_started(self, stage, info):
        self.events.append(("stage_started", (stage, info)))

    def iteration(self, stage, record, q, p):
        self.events.append(("iteration", (stage, record, np.array(q), None if p is None else np.array(p))))

    def stage_finished(self, stage, outcome, info):
        self.events.append(("stage_finished", (stage, outcome, info)))


class Forward(Observer):
    """Sends each event, numbered in order, to ``sink`` as ``(index, seq, event, args)`` as it
    happens (a hover candidate's progress; q and p are not sent)."""

    def __init__(self, sink, index: int) -> None:
        self.sink, self.index, self.seq = sink, index, 0

    def _send(self, event: str, args: tuple) -> None:
        self.sink((self.index, self.seq, event, args))
        self.seq += 1

    def stage_started(self, stage, info):
        self._send("stage_started", (stage, info))

    def iteration(self, stage, record, q, p):
        self._send("iteration", (stage, record, None, None))

    def stage_finished(self, stage, outcome, info):
        self._send("stage_finished", (stage, outcome, info))


def worker_observers(index: int, record: bool, sink, seq: int = 0) -> tuple[Observer, Observer]:
    """(the recorder, the observer to pass on): events recorded (``record``) and, as they happen,
    sent to ``sink`` (:class:`Forward`, numbered from ``seq``; in a worker: the pool's progress
    queue)."""
    rec = Recorded() if record else Observer()
    sink = sink or progress_sink()
    if sink is None:
        return rec, rec
    fwd = Forward(sink, index)
    fwd.seq = seq
    return rec, Fanout(rec, fwd)


def sent_live(obs: Observer, seq: int) -> int:
    """How many events ``obs`` (from :func:`worker_observers`) has sent live, counting from 0."""
    for o in getattr(obs, "observers", ()):
        if isinstance(o, Forward):
            return o.seq
    return seq


class LiveReplay:
    """The parent's side of :class:`Forward` and :class:`Recorded` for ``n`` tasks: ``live`` (the
    pool's ``on_progress`` when ``observer.shows_live``, else None) shows each worker event as it
    comes and counts, per task, how many were shown; :meth:`replay` then gives ``observer`` a
    task's recorded events in order, sparing it those it was already shown."""

    def __init__(self, observer: Observer, n: int) -> None:
        self.observer = observer
        self.shown = [0] * n  # per task: how many of its events reached observer.live
        self.on_progress = self._live if observer.shows_live else None

    def _live(self, item) -> None:
        index, seq, event, args = item
        self.shown[index] = seq + 1
        self.observer.live(event, args)

    def replay(self, index: int, events: list[tuple[str, tuple]]) -> None:
        for seq, (name, args) in enumerate(events):
            self.observer.replay(name, args, shown_live=seq < self.shown[index])


__all__ = ["Forward", "LiveReplay", "Recorded", "sent_live", "worker_observers"]
