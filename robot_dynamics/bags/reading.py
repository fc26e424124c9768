"""Reading a bag's topic in batches for `process`, read ahead in a thread, with progress as messages are read."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot_dynamics.bags.bagfile import BagReader
from robot_dynamics.cdr.decode import decode_jointstates
from robot_dynamics.feedforward.outputs import JOINT_STATE

DEFAULT_TOPIC = "/joint_states"
BATCH_SIZE = 16384  # messages per batch: large enough for the bulk paths, small enough for a prompt Ctrl-C
READ_AHEAD = 2  # batches read ahead of the one being processed
PROGRESS_STEP = 1024  # messages read between progress updates


@dataclass(frozen=True)
class Batch:
    """Raw messages read from the bag: log times and CDR."""

    log_ns: NDArray[np.int64]
    datas: list[bytes]


def batches(
    reader: BagReader, connections: Sequence[Any], size: int = BATCH_SIZE, on_read: Callable[[int], None] | None = None
) -> Iterator[Batch]:
    """The topic's messages, `size` at a time, in log-time order; `on_read` hears of every PROGRESS_STEP messages
    read (the progress bar). An sqlite3 bag, or a bag rosbags reads, is read ahead in a thread (see `read_ahead`);
    the mcap bulk path is not: it is Python throughout, and costs less than the GIL hand-offs a second thread
    brings."""

    def read() -> Iterator[Batch]:
        log_ns: list[int] = []
        datas: list[bytes] = []
        for found in reader.columns(connections, min(size, PROGRESS_STEP)):
            log_ns += found.log_ns
            datas += found.datas
            if on_read is not None:
                on_read(len(found.log_ns))
            if len(datas) >= size:
                yield Batch(np.array(log_ns[:size], dtype=np.int64), datas[:size])
                del log_ns[:size], datas[:size]
        if datas:
            yield Batch(np.array(log_ns, dtype=np.int64), datas)

    in_bulk_python = reader.storage == "mcap" and reader.reads_in_bulk(connections)
    return read() if in_bulk_python else read_ahead(read())


class _Failed:
    def __init__(self, error: BaseException) -> None:
        self.error = error


_END = object()


def read_ahead(items: Iterator[Any], depth: int = READ_AHEAD) -> Iterator[Any]:
    """`items`, produced by a thread up to `depth` ahead of the consumer.

    Reading a bag is Python (rosbags parses every record) and holds the GIL, but much of the rest of a batch
    — numpy copies, file writes — does not: with the next batch read meanwhile, the two overlap on two cores.
    An error in the thread is raised here; closing this generator stops the thread before it returns.
    """
    out: queue.Queue[Any] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item: Any) -> bool:
        while not stop.is_set():
            try:
                out.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for item in items:
                if not put(item):
                    return
            put(_END)
        except BaseException as exc:
            put(_Failed(exc))

    thread = threading.Thread(target=work, name="bag-read-ahead", daemon=True)
    thread.start()
    try:
        while True:
            item = out.get()
            if item is _END:
                return
            if isinstance(item, _Failed):
                raise item.error
            yield item
    finally:
        stop.set()
        thread.join()


def read_and_decode(bag: Path, topic: str = DEFAULT_TOPIC, size: int = BATCH_SIZE) -> int:
    """Only read and decode the topic (the benchmark's baseline: the same code as `process` up to the model)."""
    count = 0
    with BagReader(bag) as reader:
        with closing(batches(reader, reader.connections(topic, JOINT_STATE), size)) as stream:
            for batch in stream:
                count += decode_jointstates(batch.datas).count
    return count
