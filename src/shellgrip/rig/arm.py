"""The robot arm: an interface, an in-process simulated arm, and a UR arm over ur_rtde.

Poses are ``[x, y, z, Rx, Ry, Rz]``: position of the tool centre point in metres and an
axis-angle rotation vector in radians (the Universal Robots convention, RIG.md).  Speeds
are in m/s and accelerations in m/s^2 (``moveL``).  Every move is validated against
:class:`ArmLimits` before anything is sent, so a typo in a trial file cannot fling the
arm: a speed or acceleration above the limit, a non-finite pose or a pose outside the
workspace box raises ValueError naming the value.

:class:`URArm` needs the optional extra ``[robot]`` (PyPI ``ur-rtde``), imported only when
a UR arm is made.  ur_rtde is not thread-safe, so every call goes through one lock.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from shellgrip.rig.clock import WallClock


@dataclass(frozen=True)
class ArmLimits:
    """Move limits.

    Attributes:
        max_speed: tool speed limit (m/s); ur_rtde's default moveL speed is 0.25.
        max_acceleration: tool acceleration limit (m/s^2); ur_rtde's default is 1.2.
        workspace_min, workspace_max: corners of the allowed box for the TCP position (m),
            or None for no box.
    """

    max_speed: float = 0.25
    max_acceleration: float = 1.2
    workspace_min: tuple[float, float, float] | None = None
    workspace_max: tuple[float, float, float] | None = None

    def check(self, pose, speed: float, acceleration: float) -> np.ndarray:
        """Validate a move; returns the pose as a (6,) float array."""
        p = np.asarray(pose, dtype=float)
        if p.shape != (6,) or not np.all(np.isfinite(p)):
            raise ValueError(f"pose must be 6 finite numbers [x, y, z, Rx, Ry, Rz] (m, rad), "
                             f"got {pose!r}")
        if not (math.isfinite(speed) and 0 < speed <= self.max_speed):
            raise ValueError(f"arm speed {speed!r} m/s outside (0, {self.max_speed}] m/s; "
                             "lower it or raise ArmLimits.max_speed deliberately")
        if not (math.isfinite(acceleration) and 0 < acceleration <= self.max_acceleration):
            raise ValueError(f"arm acceleration {acceleration!r} m/s^2 outside (0, "
                             f"{self.max_acceleration}] m/s^2")
        if self.workspace_min is not None and self.workspace_max is not None:
            lo, hi = np.asarray(self.workspace_min), np.asarray(self.workspace_max)
            if np.any(p[:3] < lo) or np.any(p[:3] > hi):
                raise ValueError(f"pose position {p[:3].tolist()} m is outside the workspace "
                                 f"box {lo.tolist()} .. {hi.tolist()} m")
        return p


class Arm(Protocol):
    """What the trial runner needs from an arm."""

    limits: ArmLimits

    def move_to_pose(self, pose, speed: float, acceleration: float,
                     wait: bool = True) -> None: ...

    def current_pose(self) -> np.ndarray: ...

    def is_moving(self) -> bool: ...

    def stop(self) -> None: ...

    def close(self) -> None: ...


def trapezoid_progress(t: float, distance: float, speed: float, accel: float) -> float:
    """Distance travelled (m) after ``t`` s of a rest-to-rest trapezoidal (or triangular)
    velocity profile over ``distance`` with peak ``speed`` and ``accel``."""
    if distance <= 0 or t <= 0:
        return 0.0
    t_acc = speed / accel
    if accel * t_acc**2 >= distance:  # triangular: never reaches the peak speed
        t_acc = math.sqrt(distance / accel)
        v_peak, t_flat = accel * t_acc, 0.0
    else:
        v_peak, t_flat = speed, (distance - accel * t_acc**2) / speed
    total = 2 * t_acc + t_flat
    if t >= total:
        return distance
    if t < t_acc:
        return 0.5 * accel * t * t
    if t < t_acc + t_flat:
        return 0.5 * accel * t_acc**2 + v_peak * (t - t_acc)
    td = total - t
    return distance - 0.5 * accel * td * td


def trapezoid_duration(distance: float, speed: float, accel: float) -> float:
    """Duration (s) of the profile of :func:`trapezoid_progress`."""
    if distance <= 0:
        return 0.0
    t_acc = speed / accel
    if accel * t_acc**2 >= distance:
        return 2 * math.sqrt(distance / accel)
    return 2 * t_acc + (distance - accel * t_acc**2) / speed


class SimulatedArm:
    """An in-process arm: straight-line TCP moves with a trapezoidal speed profile in time.

    The rotation vector is interpolated linearly with the same progress (adequate for the
    small reorientations of a grasp trial; not a proper slerp).  Time comes from ``clock``
    so it runs accelerated with the simulators.

    Args:
        start_pose: initial pose (6,).
        clock: shared clock.
        limits: :class:`ArmLimits`.
    """

    def __init__(self, start_pose=(0.0, -0.3, 0.2, 0.0, math.pi, 0.0), clock=None,
                 limits: ArmLimits = ArmLimits()):
        self.clock = clock or WallClock()
        self.limits = limits
        p = np.asarray(start_pose, dtype=float)
        self._from = p.copy()
        self._to = p.copy()
        self._t0 = self.clock.now()
        self._speed = 1.0
        self._accel = 1.0
        self._lock = threading.Lock()
        self.moves: list[tuple[float, np.ndarray]] = []

    def _distance(self) -> float:
        return float(np.linalg.norm(self._to[:3] - self._from[:3]))

    def pose_at(self, t: float) -> np.ndarray:
        """Pose (6,) at clock time ``t`` (s)."""
        with self._lock:
            d = self._distance()
            if d == 0:
                return self._to.copy()
            s = trapezoid_progress(t - self._t0, d, self._speed, self._accel) / d
            return self._from + s * (self._to - self._from)

    def current_pose(self) -> np.ndarray:
        return self.pose_at(self.clock.now())

    def is_moving(self) -> bool:
        with self._lock:
            d = self._distance()
            return self.clock.now() - self._t0 < trapezoid_duration(d, self._speed,
                                                                      self._accel)

    def move_to_pose(self, pose, speed: float, acceleration: float, wait: bool = True) -> None:
        """Move the TCP in a straight line to ``pose`` (validated against the limits)."""
        target = self.limits.check(pose, speed, acceleration)
        here = self.current_pose()
        with self._lock:
            self._from, self._to = here, target
            self._t0 = self.clock.now()
            self._speed, self._accel = float(speed), float(acceleration)
            self.moves.append((self._t0, target.copy()))
            dur = trapezoid_duration(self._distance(), self._speed, self._accel)
        if wait:
            self.clock.sleep(dur)

    def stop(self) -> None:
        """Stop where the arm is now (instantaneous in the simulation)."""
        here = self.current_pose()
        with self._lock:
            self._from = self._to = here

    def close(self) -> None:
        self.stop()


class URArm:
    """A Universal Robots e-Series arm through ur_rtde (extra ``[robot]``).

    The robot must be in Remote Control mode.  Moves are ``moveL`` (linear in tool space);
    with ``wait=False`` the call returns at once and :meth:`is_moving` polls the robot.

    Args:
        host: robot IP address (URSim exposes RTDE too).
        limits: :class:`ArmLimits`.
    """

    def __init__(self, host: str, limits: ArmLimits = ArmLimits()):
        try:
            import rtde_control
            import rtde_receive
        except ImportError as exc:
            raise ImportError(
                "the UR arm needs ur_rtde: install the robot extra, "
                "pip install 'shellgrip[robot]' (PyPI package ur-rtde)"
            ) from exc
        self.limits = limits
        self._lock = threading.Lock()
        try:
            self._ctrl = rtde_control.RTDEControlInterface(host)
            self._recv = rtde_receive.RTDEReceiveInterface(host)
        except RuntimeError as exc:
            raise OSError(f"cannot connect to the UR arm at {host!r}: {exc}; is it on, in "
                          "Remote Control mode and reachable?") from None
        self._target: np.ndarray | None = None

    def move_to_pose(self, pose, speed: float, acceleration: float, wait: bool = True) -> None:
        target = self.limits.check(pose, speed, acceleration)
        with self._lock:
            ok = self._ctrl.moveL(target.tolist(), float(speed), float(acceleration),
                                  not wait)
            self._target = target
        if ok is False:
            raise OSError(f"UR moveL to {target.tolist()} was refused by the controller")

    def current_pose(self) -> np.ndarray:
        with self._lock:
            return np.asarray(self._recv.getActualTCPPose(), dtype=float)

    def is_moving(self) -> bool:
        with self._lock:
            speed = np.asarray(self._recv.getActualTCPSpeed(), dtype=float)
        return bool(np.linalg.norm(speed[:3]) > 1e-4)

    def stop(self) -> None:
        with self._lock:
            try:
                self._ctrl.stopL(self.limits.max_acceleration)
            except RuntimeError:
                pass

    def close(self) -> None:
        self.stop()
        with self._lock:
            self._ctrl.stopScript()
            self._ctrl.disconnect()
            self._recv.disconnect()
