"""Arm interface (limits, simulated trapezoidal moves), UR arm import error, cameras."""

import math
import sys

import numpy as np
import pytest

from shellgrip.rig.arm import (
    ArmLimits,
    SimulatedArm,
    URArm,
    trapezoid_duration,
    trapezoid_progress,
)
from shellgrip.rig.camera import FrameStamper, OpenCVCamera, SimulatedCamera
from shellgrip.rig.clock import SimClock

POSE = [0.1, -0.3, 0.2, 0.0, math.pi, 0.0]


def test_limits_reject_bad_moves():
    lim = ArmLimits(max_speed=0.1, max_acceleration=0.5, workspace_min=(-0.5, -0.5, 0.0),
                    workspace_max=(0.5, 0.5, 0.5))
    lim.check(POSE, 0.05, 0.2)
    with pytest.raises(ValueError, match="speed"):
        lim.check(POSE, 0.2, 0.2)
    with pytest.raises(ValueError, match="acceleration"):
        lim.check(POSE, 0.05, 0.0)
    with pytest.raises(ValueError, match="6 finite"):
        lim.check(POSE[:5], 0.05, 0.2)
    with pytest.raises(ValueError, match="workspace"):
        lim.check([0, 0, -0.1, 0, 0, 0], 0.05, 0.2)


def test_trapezoid_against_hand_values():
    # 0.1 m at 0.05 m/s, 0.5 m/s^2: 0.1 s ramps (2.5 mm each), 1.9 s cruise -> 2.1 s
    assert trapezoid_duration(0.1, 0.05, 0.5) == pytest.approx(2.1)
    assert trapezoid_progress(0.1, 0.1, 0.05, 0.5) == pytest.approx(0.0025)
    assert trapezoid_progress(1.05, 0.1, 0.05, 0.5) == pytest.approx(0.05)
    assert trapezoid_progress(5.0, 0.1, 0.05, 0.5) == pytest.approx(0.1)
    # triangular: 1 mm at 0.05 m/s, 0.5 m/s^2 -> 2 sqrt(0.001 / 0.5) s
    assert trapezoid_duration(0.001, 0.05, 0.5) == pytest.approx(2 * math.sqrt(0.002))
    # progress is monotone and continuous
    t = np.linspace(0, 2.2, 500)
    s = np.array([trapezoid_progress(x, 0.1, 0.05, 0.5) for x in t])
    assert np.all(np.diff(s) >= 0) and np.max(np.diff(s)) < 0.05 * 0.01


def test_simulated_arm_moves_in_time():
    clock = SimClock(20.0)
    arm = SimulatedArm(POSE, clock, ArmLimits())
    target = list(POSE)
    target[2] -= 0.05
    t0 = clock.now()
    arm.move_to_pose(target, speed=0.05, acceleration=0.5, wait=False)
    assert arm.is_moving()
    mid = arm.pose_at(t0 + 0.55)  # half of 1.1 s: the middle of the move
    assert mid[2] == pytest.approx(POSE[2] - 0.025, abs=2e-3)
    arm.move_to_pose(target, 0.05, 0.5, wait=True)
    assert np.allclose(arm.current_pose(), target)
    assert not arm.is_moving()
    with pytest.raises(ValueError, match="speed"):
        arm.move_to_pose(POSE, speed=2.0, acceleration=0.5)


def test_ur_arm_without_ur_rtde_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rtde_control", None)
    with pytest.raises(ImportError, match=r"shellgrip\[robot\]"):
        URArm("192.168.0.10")


def test_opencv_camera_without_cv2_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(ImportError, match=r"shellgrip\[camera\]"):
        OpenCVCamera(0)


def test_frame_stamper_indexes_samples(tmp_path):
    fs = FrameStamper("bottom")
    for t in (0.0, 0.04, 0.08):
        fs.trigger(t)
    assert [fs.index_at(x) for x in (-0.01, 0.0, 0.039, 0.04, 1.0)] == [-1, 0, 0, 1, 2]
    with pytest.raises(ValueError, match="before the previous"):
        fs.trigger(0.05)
    text = fs.write_csv(tmp_path / "frames.csv").read_text().splitlines()
    assert text[0] == "frame,t_s" and len(text) == 4


def test_simulated_camera_fps():
    clock = SimClock(10.0)
    cam = SimulatedCamera("front", fps=30.0, clock=clock).start()
    clock.sleep(2.0)
    cam.stop()
    t = np.array(cam.stamper.times)
    assert len(t) >= 55
    assert np.allclose(np.diff(t), 1 / 30)
