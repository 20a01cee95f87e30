"""The whole rig in simulation: pump and sensor simulators on real TCP sockets, coupled
through the digital twin, plus a simulated arm, all on one accelerated clock.

``SimulatedRig(config).start()`` starts a :class:`~shellgrip.rig.pump_sim.PumpSimulator`
and a :class:`~shellgrip.rig.sensor_sim.SensorSimulator` on ephemeral ports of 127.0.0.1
and returns, in :attr:`SimulatedRig.config`, the trial configuration with the pump and
sensor ports pointing at them, so the trial runner uses the real drivers unchanged.

Coupling: the sensor simulator's pressure is :meth:`DigitalTwin.update_along`, which reads
the pump model's plunger travel and the arm's TCP height at the current clock time and
steps the twin to it in clock steps of at most 50 ms (so a snap keeps its time when the
host stalls the simulator thread); the pump model stalls on the twin's last pressure.
(The pump reads a cached pressure rather than calling the twin, so the two simulator
threads never wait on each other's locks.)

The cavity P-V curve comes from ``[simulate].curve`` (CSV ``dVbar,P_Pa``), or from the
axisymmetric solver with ``use_solver = true``, or else the ILLUSTRATIVE cubic of
:func:`~shellgrip.rig.twin.illustrative_buckling_curve` (labelled as such in the ground
truth's ``pv_source``).

Fault injection (``[simulate]``): ``pump_silent_at`` (the pump stops answering that many
seconds after the trial's start), ``sensor_garbage_at`` (a burst of binary garbage),
``sensor_dead_at`` (the sensor's connection closes, like a pulled cable), ``garbage_prob``
and ``drop_prob`` (per-sample faults).
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace

from shellgrip.rig.arm import ArmLimits, SimulatedArm
from shellgrip.rig.clock import SimClock
from shellgrip.rig.config import TrialConfig
from shellgrip.rig.pump_sim import PumpSimulator, SyringePumpModel
from shellgrip.rig.sensor import SensorCalibration
from shellgrip.rig.sensor_sim import SensorSimulator
from shellgrip.rig.twin import CavityPV, DigitalTwin, GraspObject, illustrative_buckling_curve

DEFAULT_START_POSE = (0.0, -0.3, 0.05, 0.0, math.pi, 0.0)


def cavity_curve(cfg: TrialConfig) -> CavityPV:
    """The twin's P-V curve for ``cfg`` (file, solver, or the illustrative fixture)."""
    V0 = cfg.system.cavity_volume
    sim = cfg.simulate
    if sim.curve:
        return CavityPV.from_csv(sim.curve, V0)
    if sim.use_solver:
        from shellgrip.design import GripperDesign

        return CavityPV.from_design(GripperDesign())
    return illustrative_buckling_curve(V0)


class SimulatedRig:
    """Simulators + twin + arm for ``cfg`` (see the module docstring).

    Args:
        cfg: the trial configuration (its ``[simulate]`` section sets the simulation).
        with_object: False for a reference run (no object under the gripper).
        pv: override the cavity curve.
        pump_port, sensor_port: TCP ports (0: ephemeral).
    """

    def __init__(self, cfg: TrialConfig, with_object: bool = True, pv: CavityPV | None = None,
                 pump_port: int = 0, sensor_port: int = 0):
        s = cfg.simulate
        self.clock = SimClock(s.speedup)
        self.pv = pv or cavity_curve(cfg)
        start = cfg.arm.poses.get(cfg.arm.start) if cfg.arm.start else None
        self.arm = SimulatedArm(start or DEFAULT_START_POSE, self.clock,
                                ArmLimits(cfg.arm.max_speed, cfg.arm.max_acceleration))
        obj = GraspObject(s.object_radius, s.object_top_z, s.hold_stiffness,
                          s.touch_gap) \
            if with_object else None
        self.pump_model = SyringePumpModel(
            self.clock, address=cfg.pump.address, diameter=cfg.pump.diameter,
            syringe_volume=cfg.pump.syringe_volume, plunger_start=cfg.system.syringe_start,
            stall_pressure=s.stall_pressure)
        self.twin = DigitalTwin(self.pv, cfg.system.syringe_start, cfg.system.tubes, obj,
                                plunger=self.pump_model.net_withdrawn,
                                arm_z=lambda: float(self.arm.current_pose()[2]),
                                film_offset=s.film_offset, clock=self.clock,
                                p_atm=cfg.system.p_atm)
        self.pump_model.pressure_source = lambda: self.twin.last_p
        cal = SensorCalibration(cfg.sensor.supply_V, cfg.sensor.adc_ref_V,
                                cfg.sensor.gripper_port)
        self.pump_server = PumpSimulator(self.pump_model, port=pump_port)
        self.sensor_server = SensorSimulator(None, self.clock,
                                             pressure_along=self.twin.update_along,
                                             rate_hz=cfg.sensor.rate_hz, noise_Pa=s.noise_Pa,
                                             offset_Pa=s.offset_Pa, calibration=cal,
                                             garbage_prob=s.garbage_prob,
                                             drop_prob=s.drop_prob, seed=s.seed,
                                             port=sensor_port)
        self._cfg = cfg
        self.config = cfg
        #: trial clock minus the simulated board's micros() clock (s): the simulator
        #: stamps samples with the simulation clock itself
        self.device_clock_offset = 0.0
        self._stop = threading.Event()
        self._trial_started = threading.Event()
        self.t_trial = 0.0
        self._faults: threading.Thread | None = None
        self.faults_fired: list[tuple[str, float]] = []

    def start(self) -> SimulatedRig:
        self.pump_server.start()
        self.sensor_server.start()
        cfg = self._cfg
        self.config = replace(
            cfg, pump=replace(cfg.pump, port=self.pump_server.url),
            sensor=replace(cfg.sensor, port=self.sensor_server.url, reset_wait_s=0.0))
        s = cfg.simulate
        if any(x is not None for x in (s.pump_silent_at, s.sensor_garbage_at,
                                       s.sensor_dead_at)):
            self._faults = threading.Thread(target=self._inject, daemon=True, name="faults")
            self._faults.start()
        return self

    def mark_trial_start(self, t: float) -> None:
        """The runner's trial start (clock time): fault times count from it."""
        self.t_trial = t
        self._trial_started.set()

    def _inject(self) -> None:
        s = self._cfg.simulate
        while not self._trial_started.wait(0.01):
            if self._stop.is_set():
                return
        todo = []
        if s.pump_silent_at is not None:
            todo.append((s.pump_silent_at, "pump_silent", self.pump_server.go_silent))
        if s.sensor_garbage_at is not None:
            todo.append((s.sensor_garbage_at, "sensor_garbage", self.sensor_server.emit_garbage))
        if s.sensor_dead_at is not None:
            todo.append((s.sensor_dead_at, "sensor_dead", self.sensor_server.stop))
        todo.sort(key=lambda x: x[0])
        while todo and not self._stop.is_set():
            if self.clock.now() >= self.t_trial + todo[0][0]:
                t, name, f = todo.pop(0)
                f()
                self.faults_fired.append((name, self.clock.now()))
            else:
                self._stop.wait(0.005)

    def ground_truth(self, t_start: float = 0.0) -> dict:
        """The twin's ground truth, event times shifted to the trial's time origin."""
        gt = self.twin.ground_truth()
        for e in gt["events"]:
            e["t_s"] -= t_start if math.isfinite(t_start) else 0.0
        gt["faults_injected"] = [{"fault": n, "t_s": t - (t_start if math.isfinite(t_start)
                                                         else 0.0)}
                                 for n, t in self.faults_fired]
        gt["sensor_sim"] = {"garbage_lines": self.sensor_server.n_garbage,
                            "dropped": self.sensor_server.n_dropped}
        return gt

    def stop(self) -> None:
        self._stop.set()
        if self._faults is not None:
            self._faults.join(1.0)
        self.sensor_server.stop()
        self.pump_server.stop()
