"""Cameras: frame timestamps on the trial clock, and the frame index of every sample.

Two ways to tie frames to samples (RIG.md):

* software capture - :class:`OpenCVCamera` (extra ``[camera]``, OpenCV imported lazily)
  grabs frames and stamps each with the same clock the pressure samples use (the midpoint
  of the grab call, so the stamp error is at most half the grab duration);
* hardware triggers - each frame's exposure pulse (or the pulse that triggers the camera)
  calls :meth:`FrameStamper.trigger`; no OpenCV needed.

Either way a :class:`FrameStamper` holds the frame times and answers
:meth:`FrameStamper.index_at`: the index of the latest frame at or before a sample's time
(-1 before the first frame), which the trial runner writes in a ``frame_<name>`` column.
"""

from __future__ import annotations

import bisect
import threading
from pathlib import Path

from shellgrip.rig.clock import WallClock


class FrameStamper:
    """Frame times (s, on the trial clock) of one camera, in increasing order."""

    def __init__(self, name: str = "front", clock=None):
        self.name = name
        self.clock = clock or WallClock()
        self.times: list[float] = []
        self._lock = threading.Lock()

    def trigger(self, t: float | None = None) -> int:
        """Record a frame at time ``t`` (default: now); returns its index.

        A trigger earlier than the previous one is an error in the trigger source (the
        clock is monotonic), so it raises ValueError instead of corrupting the order.
        """
        t = self.clock.now() if t is None else float(t)
        with self._lock:
            if self.times and t < self.times[-1]:
                raise ValueError(f"camera {self.name!r}: trigger at {t} s before the previous "
                                 f"frame at {self.times[-1]} s")
            self.times.append(t)
            return len(self.times) - 1

    def index_at(self, t: float) -> int:
        """Index of the last frame at or before ``t`` (s); -1 before the first frame."""
        with self._lock:
            return bisect.bisect_right(self.times, t) - 1

    def __len__(self) -> int:
        return len(self.times)

    def write_csv(self, path) -> Path:
        """Write ``frame,t_s`` rows (the frame-time table next to the trial CSV)."""
        path = Path(path)
        with self._lock:
            rows = [f"{i},{t!r}" for i, t in enumerate(self.times)]
        path.write_text("frame,t_s\n" + "".join(r + "\n" for r in rows))
        return path


class SimulatedCamera:
    """A camera that only produces frame times at ``fps`` on the clock (a thread), for
    rehearsing the frame-index stamping without OpenCV or hardware."""

    def __init__(self, name: str = "front", fps: float = 30.0, clock=None):
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        self.stamper = FrameStamper(name, clock)
        self.fps = float(fps)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> SimulatedCamera:
        clock = self.stamper.clock
        t0 = clock.now()

        def run():
            k = 0
            while not self._stop.is_set():
                t = t0 + k / self.fps
                if clock.now() >= t:
                    self.stamper.trigger(t)
                    k += 1
                else:
                    self._stop.wait(min(0.01, (t - clock.now()) / clock.speedup + 1e-4))

        self._thread = threading.Thread(target=run, daemon=True, name="sim-camera")
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)


class OpenCVCamera:
    """Frame capture through OpenCV (extra ``[camera]``), stamped on the trial clock.

    Args:
        source: camera index (0, 1, ...) or a video URL/file for ``cv2.VideoCapture``.
        name: camera name (``front``, ``bottom``), used for the CSV column.
        clock: the trial clock.
        out_dir: if given, frames are saved there as ``<name>_<index>.png``.
    """

    def __init__(self, source=0, name: str = "front", clock=None, out_dir=None):
        try:
            import cv2
        except ImportError as exc:
            raise ImportError("camera capture needs OpenCV: install the camera extra, "
                              "pip install 'shellgrip[camera]' (opencv-python-headless)"
                              ) from exc
        self._cv2 = cv2
        self.cap = cv2.VideoCapture(source)
        if not self.cap.isOpened():
            raise OSError(f"cannot open camera {source!r}; check the index or URL")
        self.stamper = FrameStamper(name, clock)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def grab(self):
        """Read one frame; returns ``(index, t, frame)`` with ``t`` the grab midpoint (s)."""
        clock = self.stamper.clock
        t_a = clock.now()
        ok, frame = self.cap.read()
        t_b = clock.now()
        if not ok:
            raise OSError(f"camera {self.stamper.name!r}: frame grab failed")
        i = self.stamper.trigger(0.5 * (t_a + t_b))
        if self.out_dir is not None:
            self._cv2.imwrite(str(self.out_dir / f"{self.stamper.name}_{i:06d}.png"), frame)
        return i, self.stamper.times[i], frame

    def start(self) -> OpenCVCamera:
        """Grab continuously in a thread until :meth:`stop`."""
        def run():
            while not self._stop.is_set():
                try:
                    self.grab()
                except OSError:
                    break
        self._thread = threading.Thread(target=run, daemon=True, name="cv-camera")
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.cap.release()
