"""Bulk frames (particle clouds, body frames) off the step's critical path and lossless.

The stepping thread hands each serialised frame to a bounded queue and goes on; a thread of its
own sends them on a BLOCK publisher at background priority, so a slow recorder or a congested
link holds up that thread, never a step, and no frame is dropped on the wire. Only when the
queue is full (the log cannot keep up with the frames asked for for `capacity` frames in a
row) is a frame dropped, and counted: the run's summary and its log say how many."""
import queue
import threading


class FrameQueue:
    """put(data, attachment) never blocks; close() sends what is queued and returns the counts
    (asked, sent, dropped)."""

    def __init__(self, publisher, capacity: int = 8):
        self.pub, self.q = publisher, queue.Queue(maxsize=capacity)
        self.asked = self.sent = self.dropped = 0
        self.error = None
        self.thread = threading.Thread(target=self._drain, name="frames", daemon=True)
        self.thread.start()

    def put(self, data: bytes, attachment: bytes = None) -> bool:
        """Queue one frame; False (and counted as dropped) when the queue is full."""
        self.asked += 1
        try:
            self.q.put_nowait((data, attachment))
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def _drain(self):
        while True:
            item = self.q.get()
            if item is None:
                self.q.task_done()
                return
            try:
                self.pub.put(item[0], attachment=item[1])
                self.sent += 1
            except Exception as e:  # a closed session: keep the first cause for the summary
                self.error = self.error or f"{type(e).__name__}: {e}"
                self.dropped += 1
            finally:
                self.q.task_done()

    def wait_sent(self) -> None:
        """Block until every queued frame has been handed to Zenoh (a checkpoint needs the
        frames of the steps before it on their way to the log)."""
        self.q.join()

    def close(self, timeout: float = 60.0) -> tuple:
        """Send every queued frame (up to timeout seconds), stop the thread; (asked, sent,
        dropped)."""
        try:
            self.q.put(None, timeout=timeout)
        except queue.Full:
            pass
        self.thread.join(timeout)
        return self.asked, self.sent, self.dropped
