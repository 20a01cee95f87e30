"""The grasp-trial runner: one timed sequence on the rig (or its simulation), recorded.

``run_trial(config)`` executes the ``[[step]]`` sequence of a :class:`TrialConfig`
(deflate / idle / inflate with synchronised arm moves), reads every pressure sample,
tracks the syringe volume from the pump's ``status``, applies the compressibility
correction of SPEC section 7, runs the online detectors of :mod:`shellgrip.sensing` when a
reference is given, prints key points as they happen, re-renders a live P-V plot, and
enforces the safety limits.  With ``simulate=True`` the same code runs against the TCP
simulators coupled through the digital twin (:mod:`shellgrip.rig.simrig`).

Timing and volumes.  All times are on one clock (wall or simulated).  A sample's time is
its device time (the Arduino's ``micros()``) plus a fixed offset, the smallest observed
``host time - device time`` during autozero (the read latency floor).  The syringe volume
at a sample's time is interpolated between the two pump polls around it: the pump moves
at its set rate from a poll where it was running until the next poll's volume is reached,
so samples are written once a later poll is known (a lag of one poll interval,
``[pump].poll``).  Samples are written through :class:`shellgrip.sensing.TrialWriter`
(flushed and fsynced every second); a crash loses at most that second plus one poll.

Safety.  A pressure outside ``[p_min, p_max]``, a net withdrawn volume above
``max_deflated``, the trial ``timeout``, any pump error (timeout, stall, bad reply) or
Ctrl-C stops the pump and the arm, keeps and closes the data file, and ends the trial with
``aborted`` set to the reason.
"""

from __future__ import annotations

import bisect
import json
import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shellgrip.rig.clock import WallClock
from shellgrip.rig.compressibility import cavity_volume_change
from shellgrip.rig.config import ML, TrialConfig
from shellgrip.rig.pump import PHDUltra, PumpError
from shellgrip.rig.sensor import PressureSensor, SensorCalibration, counts_to_pressure

#: wall seconds without a sensor sample that stop a trial
SENSOR_SILENCE_S = 2.0


@dataclass(frozen=True)
class TrialResult:
    """What a trial produced (times in s from the trial start, SI units).

    ``events``: key points detected online; ``ground_truth``: the digital twin's key points
    (simulation only); ``aborted``: None for a complete sequence, else the reason.
    """

    path: str
    n_samples: int
    aborted: str | None
    events: tuple = ()
    ground_truth: dict | None = None
    sensor_stats: dict = field(default_factory=dict)
    duration_s: float = 0.0
    elapsed_wall_s: float = 0.0
    files: tuple = ()
    reference: bool = False

    def to_dict(self) -> dict:
        return {"out": self.path, "n_samples": self.n_samples, "aborted": self.aborted,
                "complete": self.aborted is None, "reference": self.reference,
                "events": list(self.events), "ground_truth": self.ground_truth,
                "sensor_stats": self.sensor_stats, "duration_s": self.duration_s,
                "elapsed_wall_s": self.elapsed_wall_s, "files": list(self.files)}


class PumpTrack:
    """Net withdrawn syringe volume (m^3) over time, from the pump's answers.

    The plunger moves at a constant rate from the moment it starts until it stops, so a
    run is v(t) = v0 + rate (t - t0) clipped at its final volume.  The start time t0 is
    pinned down by every answer: the ``run`` command was answered in [t_a, t_b], so t0 lies
    there; a ``status`` answered in [t_a, t_b] reading volume v means t0 lies in
    [t_a - (v - v0)/rate, t_b - (v - v0)/rate].  The estimate is the middle of the
    intersection of these intervals, which gets tighter with every poll however much the
    individual round trips jitter (USB latency on the rig, thread scheduling in the
    simulation).  Volumes are known up to the start of the latest answer (:attr:`t_known`).
    """

    def __init__(self, v0: float = 0.0, t0: float = 0.0):
        self.v_initial = v0
        self.runs: list[dict] = []
        self.t_known = t0

    @property
    def running(self) -> bool:
        return bool(self.runs) and self.runs[-1]["v_end"] is None

    def start_run(self, t_a: float, t_b: float, v0: float, rate: float) -> None:
        """The pump was told to run at ``rate`` (m^3/s, signed) and answered in [t_a, t_b]."""
        self.runs.append({"lo": t_a, "hi": t_b, "v0": v0, "rate": rate, "v_end": None})
        self.t_known = max(self.t_known, t_a)

    def _t0(self, r: dict) -> float:
        return 0.5 * (r["lo"] + r["hi"])

    def poll(self, t_a: float, t_b: float, v: float, running: bool,
             rate: float | None = None) -> None:
        """A ``status`` answered in [t_a, t_b]: net volume ``v``, still ``running``;
        ``rate`` (signed m^3/s), if given, is the pump's own report of its rate."""
        if self.running:
            r = self.runs[-1]
            if rate:
                r["rate"] = rate
            if running:
                d = (v - r["v0"]) / r["rate"]
                lo, hi = max(r["lo"], t_a - d), min(r["hi"], t_b - d)
                if lo > hi:  # inconsistent (a rate slightly off): trust the latest answer
                    lo, hi = t_a - d, t_b - d
                r["lo"], r["hi"] = lo, hi
            else:
                r["v_end"] = v
        self.t_known = max(self.t_known, t_a)

    def hold(self, t_a: float) -> None:
        """An answer while the pump is idle: nothing moved up to ``t_a``."""
        self.t_known = max(self.t_known, t_a)

    def volume_at(self, t: float) -> float:
        v = self.v_initial
        for r in self.runs:
            t0 = self._t0(r)
            if t < t0:
                return r["v0"]  # before this run: where the previous one ended
            v = r["v0"] + r["rate"] * (t - t0)
            if r["v_end"] is not None:
                v = min(v, r["v_end"]) if r["rate"] > 0 else max(v, r["v_end"])
        return v

    def stop_time(self) -> float:
        """When the last run's plunger stopped (s): t0 + (v_end - v0) / rate."""
        r = self.runs[-1]
        if r["v_end"] is None:
            return self.t_known
        return self._t0(r) + (r["v_end"] - r["v0"]) / r["rate"]


class _Phases:
    """Phase intervals [begin, end) of the steps; gaps between steps are idle."""

    def __init__(self):
        self.begin: list[float] = []
        self.end: list[float | None] = []
        self.name: list[str] = []

    def open(self, name: str, t: float) -> None:
        self.begin.append(t)
        self.end.append(None)
        self.name.append(name)

    def close(self, t: float) -> None:
        self.end[-1] = t

    def at(self, t: float) -> str | None:
        i = bisect.bisect_right(self.begin, t) - 1
        if i < 0:
            return None
        e = self.end[i]
        if e is None or t < e:
            return self.name[i]
        return "idle"  # between a pump stop and the next step: the plunger is still


def _event_dict(e, t_offset: float = 0.0) -> dict:
    """Normalise a detector event object (dataclass, dict) into a JSON-able dict."""
    d = e if isinstance(e, dict) else (e.to_dict() if hasattr(e, "to_dict")
                                       else dict(getattr(e, "__dict__", {})))
    kind = getattr(e, "type", None) or d.get("type") or d.get("kind") or type(e).__name__
    out = {"kind": str(kind)}
    sub = getattr(e, "kind", None) if hasattr(e, "type") else None
    if sub:
        out["passage_kind"] = sub  # sensing's passage events: 'insertion' / 'removal'
    if getattr(e, "dV_m3", None) is not None and "dV_m3" not in d:
        d = dict(d, dV_m3=e.dV_m3)
    t = d.get("t_s", d.get("t"))
    dv = d.get("dV_m3", d.get("dV"))
    out["t_s"] = None if t is None else float(t) - t_offset
    if dv is not None:
        out["dV_mL"] = float(dv) / ML
    elif "dV_mL" in d:
        out["dV_mL"] = float(d["dV_mL"])
    p = d.get("p_Pa", d.get("p"))
    if p is not None:
        out["p_Pa"] = float(p)
    di, ix = getattr(e, "decided_index", None), getattr(e, "index", None)
    if di is not None and ix is not None:
        out["latency_samples"] = int(di) - int(ix)  # streaming decision delay
    for k, v in d.items():
        if k not in out and isinstance(v, (int, float, str, bool)) and k not in (
                "t", "dV", "p", "dV_m3"):
            out[k] = v
    return out


class OnlineDetection:
    """Adapter to the sensing package's streaming detector, fed sample by sample.

    ``None`` detector when the sensing package has no streaming detector (then the trial
    is recorded without live key points, and says so).
    """

    def __init__(self, reference_trial: str | None, log=print):
        self.detector = None
        self.note = None
        if reference_trial is None:
            self.note = "no reference trial: key points are not detected live"
            return
        try:
            from shellgrip.sensing import StreamingDetector  # type: ignore[attr-defined]
        except ImportError:
            try:
                from shellgrip.sensing.streaming import StreamingDetector  # type: ignore
            except ImportError:
                self.note = ("shellgrip.sensing has no StreamingDetector in this "
                             "installation: key points are not detected live")
                return
        from shellgrip.sensing.trial import read_trial

        self.detector = StreamingDetector(read_trial(reference_trial))

    def update(self, t: float, dV: float, p: float, phase: str) -> list:
        if self.detector is None:
            return []
        return list(self.detector.update(t, dV, p, phase) or [])

    def finish(self) -> list:
        if self.detector is None:
            return []
        for name in ("finish", "flush", "close"):
            f = getattr(self.detector, name, None)
            if callable(f):
                return list(f() or [])
        return []


def _make_arm(cfg: TrialConfig, clock, sim):
    from shellgrip.rig.arm import ArmLimits, URArm

    limits = ArmLimits(max_speed=cfg.arm.max_speed, max_acceleration=cfg.arm.max_acceleration)
    if cfg.arm.kind == "none":
        return sim.arm if sim is not None else None
    if sim is not None:
        return sim.arm
    if cfg.arm.kind == "simulated":
        from shellgrip.rig.arm import SimulatedArm

        start = cfg.arm.poses.get(cfg.arm.start) if cfg.arm.start else None
        return SimulatedArm(start or (0, -0.3, 0.2, 0, math.pi, 0), clock, limits)
    return URArm(cfg.arm.host, limits)


def run_trial(cfg: TrialConfig, simulate: bool = False, reference: bool = False,
              log=print, progress_s: float = 1.0) -> TrialResult:
    """Run the trial of ``cfg``; see the module docstring.  Returns a :class:`TrialResult`.

    Args:
        cfg: the trial configuration.
        simulate: run against the simulators and the digital twin (no hardware).
        reference: a reference run (no object in the simulation, no detection).
        log: line printer for progress and key points.
        progress_s: wall seconds between progress lines.
    """
    from shellgrip.sensing.trial import TrialWriter

    wall0 = time.monotonic()
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sim = None
    if cfg.live_plot_s > 0:
        import matplotlib.backends.backend_agg  # noqa: F401  (slow import: before any clock)
    if simulate:
        from shellgrip.rig.simrig import SimulatedRig

        sim = SimulatedRig(cfg, with_object=not reference).start()
        cfg = sim.config
        clock = sim.clock
    else:
        clock = WallClock()
    aborted: str | None = None
    events: list[dict] = []
    files = [str(out)]
    pump = sensor = arm = writer = live = detection = None
    pump_failed = False
    cams = []
    n_written = 0
    t_start = math.nan
    try:
        pc, sc = cfg.pump, cfg.sensor
        pump = PHDUltra.open(pc.port, baudrate=pc.baudrate, xonxoff=pc.xonxoff,
                             address=pc.address, line_ending=pc.line_ending,
                             timeout=pc.timeout, status_time_scale=pc.status_time_scale)
        cal = SensorCalibration(supply_V=sc.supply_V, adc_ref_V=sc.adc_ref_V,
                                gripper_port=sc.gripper_port)
        sensor = PressureSensor.open(sc.port, baudrate=sc.baudrate, calibration=cal,
                                     reset_wait_s=sc.reset_wait_s, clock=clock,
                                     rate_hz=sc.rate_hz)
        arm = _make_arm(cfg, clock, sim)
        pump.stop()
        pump.set_diameter(pc.diameter)
        pump.set_syringe_volume(pc.syringe_volume)
        pump.clear_volumes()
        pump.clear_target_volume()
        if arm is not None and cfg.arm.start:
            arm.move_to_pose(cfg.arm.poses[cfg.arm.start], cfg.arm.speed, cfg.arm.acceleration,
                             wait=True)
        for cc in cfg.cameras:
            cams.append(_make_camera(cc, clock, out))
        # -- autozero at atmosphere and the device -> host clock offset -------------------
        sensor.start()
        zero_counts, offsets = [], []
        first = []
        wall_first = time.monotonic() + 5.0  # a stream that starts late is waited for
        while not first and time.monotonic() < wall_first:
            first = sensor.read()
        t_end = clock.now() + sc.autozero_s
        wall_end = time.monotonic() + sc.autozero_s / clock.speedup + 10.0
        while clock.now() < t_end and time.monotonic() < wall_end:
            for smp in sensor.read():
                zero_counts.append(smp.counts)
                offsets.append(smp.t_host - smp.t_device)
        if len(zero_counts) < 10:
            raise OSError(f"the sensor sent {len(zero_counts)} samples during autozero "
                          f"({sc.autozero_s:g} s) on {sc.port}; check port, baud rate and "
                          f"firmware (stats {sensor.stats.to_dict()})")
        zero = float(np.mean(counts_to_pressure(zero_counts, cal)))
        sensor.calibration = cal = replace(cal, offset_Pa=zero)
        # device clock -> trial clock: on hardware the smallest observed delay (the
        # latency floor); in simulation the board's micros() *is* the simulation clock
        dev_offset = sim.device_clock_offset if sim is not None else float(np.min(offsets))
        log(f"[rig] autozero offset {zero:.1f} Pa from {len(zero_counts)} samples")

        detection = OnlineDetection(None if reference else cfg.reference_trial, log)
        if detection.note and not reference:
            log(f"[rig] note: {detection.note}")
        ref_curve = _reference_curve(cfg.reference_trial) if not reference else None
        extra_cols = ["syringe_dV_mL", "adc_raw", "seq", "t_device_s"] + [
            f"frame_{c.stamper.name}" for c in cams]
        V0 = cfg.system.V0_system
        meta = {"trial": cfg.name, "source": cfg.source, "simulated": simulate,
                "reference": reference, "sample_rate_Hz": sc.rate_hz,
                "sensor_calibration": cal.to_dict(),
                "system": {"syringe_start_mL": cfg.system.syringe_start / ML,
                           "tubes_mL": cfg.system.tubes / ML,
                           "cavity_mL": cfg.system.cavity_volume / ML,
                           "V0_system_mL": V0 / ML, "p_atm_Pa": cfg.system.p_atm},
                "steps": [{"action": s.action, "volume_mL": s.volume / ML,
                           "rate_mL_min": s.rate / ML * 60, "duration_s": s.duration}
                          for s in cfg.steps],
                "pump": {"port": pc.port, "address": pc.address,
                         "diameter_mm": pc.diameter * 1e3},
                "compressibility_correction": "SPEC section 7, Boyle, V0_system above"}
        writer = TrialWriter(out, extra_columns=extra_cols, metadata=meta)
        if cfg.live_plot_s > 0:
            live = LivePlotter(out, cfg, ref_curve)
            files += [str(live.plot.png), str(live.plot.html)]

        # -- the sequence ------------------------------------------------------------------
        t_start = clock.now()
        track = PumpTrack(0.0, t_start)
        phases = _Phases()
        pending: deque = deque()
        net_base = 0.0
        k = -1
        step_begin = t_start
        moves: list[tuple[float, tuple]] = []
        sign = 0.0
        next_poll = t_start
        next_progress = time.monotonic()
        last_written_t = -math.inf
        last_p = 0.0
        last_sample_wall = time.monotonic()
        t_final = math.inf
        pump_running = False
        done = False

        def begin_step(idx: int, t_now: float):
            nonlocal step_begin, moves, sign, pump_running
            st = cfg.steps[idx]
            step_begin = t_now
            moves = sorted((t_now + m.at, cfg.arm.poses[m.pose]) for m in st.arm)
            if st.action == "idle":
                sign, pump_running = 0.0, False
                phases.open("idle", t_now)
                log(f"[rig] t={t_now - t_start:7.2f} s  step {idx + 1}: idle "
                    f"{st.duration:g} s")
                return
            pump.clear_volumes()
            if st.action == "deflate":
                pump.set_withdraw_rate(st.rate)
                sign = 1.0
            else:
                pump.set_infuse_rate(st.rate)
                sign = -1.0
            pump.set_target_volume(st.volume)
            ta = clock.now()
            pump.withdraw() if sign > 0 else pump.infuse()
            tb = clock.now()
            t_cmd = 0.5 * (ta + tb)  # the plunger starts when the pump reads the line
            pump_running = True
            phases.open(st.action, t_cmd)
            track.start_run(ta, tb, net_base, sign * st.rate)
            log(f"[rig] t={t_cmd - t_start:7.2f} s  step {idx + 1}: {st.action} "
                f"{st.volume / ML:g} mL at {st.rate / ML * 60:g} mL/min")

        def write_known(upto: float):
            nonlocal n_written, last_written_t, last_p, aborted, t_final
            while pending and pending[0].t_device + dev_offset <= upto:
                smp = pending.popleft()
                t = smp.t_device + dev_offset
                ph = phases.at(t)
                if ph is None or t <= last_written_t or t >= t_final:
                    continue  # before the first step, repeated, or after the last step
                s_vol = track.volume_at(t)
                p = float(counts_to_pressure(smp.counts, cal))
                dvc = float(cavity_volume_change(s_vol, p, V0, cfg.system.p_atm))
                extra = {"syringe_dV_mL": s_vol / ML, "adc_raw": smp.counts, "seq": smp.seq,
                         "t_device_s": smp.t_device}
                for c in cams:
                    extra[f"frame_{c.stamper.name}"] = c.stamper.index_at(t)
                writer.write(t - t_start, dvc, p, ph, **extra)
                n_written += 1
                last_written_t = t
                last_p = p
                if live is not None:
                    live.plot.add(dvc, p, ph)
                for e in detection.update(t - t_start, dvc, p, ph):
                    d = _event_dict(e)
                    d["online"] = True
                    events.append(d)
                    if live is not None:
                        live.plot.add_event(d)
                    log(f"[key point] {d['kind']} at t={d.get('t_s', float('nan')):.2f} s "
                        f"dV={d.get('dV_mL', float('nan')):.2f} mL "
                        f"p={d.get('p_Pa', float('nan')):.1f} Pa")
                if aborted is None and not (cfg.safety.p_min <= p <= cfg.safety.p_max):
                    aborted = (f"safety: pressure {p:.0f} Pa outside [{cfg.safety.p_min:g}, "
                               f"{cfg.safety.p_max:g}] Pa at t={t - t_start:.2f} s")

        k = 0
        if sim is not None:
            sim.mark_trial_start(t_start)
        try:
            begin_step(0, t_start)
            while not done and aborted is None:
                now = clock.now()
                try:
                    got = sensor.read()
                except OSError as exc:  # cable pulled, board gone
                    aborted = f"sensor: {exc}"
                    break
                if got:
                    pending.extend(got)
                    last_sample_wall = time.monotonic()
                elif time.monotonic() - last_sample_wall > SENSOR_SILENCE_S:
                    aborted = (f"sensor: no samples for {SENSOR_SILENCE_S:g} s (stats "
                               f"{sensor.stats.to_dict()})")
                    break
                # arm moves due now
                while moves and moves[0][0] <= now:
                    _, pose = moves.pop(0)
                    if arm is not None:
                        arm.move_to_pose(pose, cfg.arm.speed, cfg.arm.acceleration, wait=False)
                if now >= next_poll:
                    next_poll = now + cfg.pump.poll_s
                    ta = clock.now()
                    stp = pump.status()
                    tb = clock.now()
                    tp = 0.5 * (ta + tb)
                    st = cfg.steps[k]
                    if st.action == "idle":
                        track.hold(ta)
                        if tp >= step_begin + st.duration:
                            phases.close(step_begin + st.duration)
                            k += 1
                    else:
                        net = net_base + sign * stp.volume
                        track.poll(ta, tb, net, stp.running,
                                   sign * stp.rate if stp.rate > 0 else None)
                        if not stp.running and stp.volume < 0.99 * st.volume:
                            aborted = (f"pump stopped after {stp.volume / ML:.3g} mL of "
                                       f"{st.volume / ML:g} mL ({stp.state}, flags "
                                       f"{stp.flags!r}): syringe end or limit switch?")
                        if not stp.running:
                            phases.close(track.stop_time())
                            net_base = net
                            pump_running = False
                            k += 1
                    if net_base + (sign * stp.volume if pump_running else 0.0) > \
                            cfg.safety.max_deflated:
                        aborted = (f"safety: net deflated volume above "
                                   f"{cfg.safety.max_deflated / ML:g} mL")
                    if aborted is None and k < len(cfg.steps) and phases.end[-1] is not None:
                        begin_step(k, clock.now())
                    elif k >= len(cfg.steps):
                        done = True
                        t_final = phases.end[-1]  # the trial ends with its last step
                write_known(_known_until(track.t_known, cams, clock.now()))
                if aborted is None and now - t_start > cfg.safety.timeout:
                    aborted = f"safety: trial timeout {cfg.safety.timeout:g} s"
                if time.monotonic() >= next_progress:
                    next_progress = time.monotonic() + progress_s
                    log(f"[rig] t={now - t_start:7.2f} s  phase={phases.at(now) or '-'}  "
                        f"syringe={track.volume_at(track.t_known) / ML:6.2f} mL  "
                        f"p={last_p:7.1f} Pa  samples={n_written}")
                    writer.sync()
                if live is not None:
                    live.plot.maybe_render()
        except PumpError as exc:
            aborted = f"pump: {exc}"
            pump_failed = True  # the driver has already tried to send stop
        except KeyboardInterrupt:
            aborted = "interrupted (Ctrl-C)"
        if aborted is not None:
            log(f"[rig] STOPPING: {aborted}")
            if arm is not None:
                arm.stop()
            if not pump_failed:
                pump.safe_stop()
                try:  # where the plunger really stopped: the volumes up to now are known
                    ta = clock.now()
                    stp = pump.status(raise_on_stall=False)
                    tb = clock.now()
                    if track.running:
                        track.poll(ta, tb, net_base + sign * stp.volume, False)
                    else:
                        track.hold(ta)
                except PumpError:
                    pump_failed = True
            if phases.end and phases.end[-1] is None:
                phases.close(clock.now())
        # drain the samples still in flight up to the end of the sequence (or the abort)
        t_last = min(t_final, track.t_known)
        wall_end = time.monotonic() + 1.0
        while time.monotonic() < wall_end:
            try:
                got = sensor.read()
            except OSError:
                break
            pending.extend(got)
            if pending and pending[-1].t_device + dev_offset >= t_last:
                break
        write_known(track.t_known)
        if aborted is not None:
            # samples after the last pump reading have no known syringe volume: they are
            # kept, raw, in a side file instead of being given an invented volume
            try:
                pending.extend(sensor.read())
            except OSError:
                pass
            if pending:
                side = out.with_name(out.stem + "_unsynced.csv")
                with open(side, "w") as fh:
                    fh.write("# samples after the last pump reading (no syringe volume)\n"
                             "t_s,p_Pa,adc_raw,seq\n")
                    for smp in pending:
                        t = smp.t_device + dev_offset - t_start
                        p = float(counts_to_pressure(smp.counts, cal))
                        fh.write(f"{t!r},{p!r},{smp.counts},{smp.seq}\n")
                files.append(str(side))
                log(f"[rig] {len(pending)} samples after the last pump reading -> {side}")
                pending.clear()
        for e in detection.finish():
            d = _event_dict(e)
            d["online"] = True
            events.append(d)
            log(f"[key point] {d['kind']} (final) at t={d.get('t_s', float('nan')):.2f} s")
    finally:
        truth = None
        if pump is not None and not pump_failed:
            pump.safe_stop()
        if arm is not None:
            arm.stop()
        for c in cams:
            c.stop()
            files.append(str(c.stamper.write_csv(out.with_name(
                f"{out.stem}_frames_{c.stamper.name}.csv"))))
        stats = sensor.stats.to_dict() if sensor is not None else {}
        if sensor is not None:
            sensor.close()
        if pump is not None:
            pump.close()
        if sim is not None:
            truth = sim.ground_truth(t_start)
            sim.stop()
        if writer is not None and not reference and cfg.reference_trial and \
                detection is not None and detection.detector is None and n_written > 0:
            events.extend(_offline_events(writer, cfg.reference_trial, log))
        if writer is not None:
            writer.metadata.update({"aborted": aborted, "events": events,
                                    "sensor_stats": stats, "ground_truth": truth})
            writer.close()
        if live is not None:
            if truth is not None:
                live.plot.truth = truth["events"]
            live.plot.render()
    result = TrialResult(str(out), n_written, aborted, tuple(events), truth, stats,
                         float(last_written_t - t_start) if n_written else 0.0,
                         time.monotonic() - wall0, tuple(files), reference)
    return result


def _known_until(t_pump: float, cams, now: float) -> float:
    """Samples are written up to the last pump poll and, so that their frame index is
    final, up to the last frame of each camera - unless a camera has been silent for
    more than half a second (then it no longer holds the data back)."""
    t = t_pump
    for c in cams:
        times = c.stamper.times
        if times and now - times[-1] < 0.5:
            t = min(t, times[-1])
    return t


def _offline_events(writer, reference_trial: str, log) -> list[dict]:
    """Without a streaming detector, run the offline detectors on the recorded file at
    the end (events flagged ``"online": False``); never fails the trial."""
    from shellgrip.sensing.trial import read_trial

    try:
        from shellgrip.sensing.detectors import detect
    except ImportError:
        return []
    try:
        writer.sync()
        det = detect(read_trial(writer.path, with_sidecar=False), read_trial(reference_trial))
    except (ValueError, OSError) as exc:
        log(f"[rig] offline detection failed: {exc}")
        return []
    out = []
    for e in det.events:
        d = _event_dict(e)
        d["online"] = False
        out.append(d)
        log(f"[key point] {d['kind']} (offline) at t={d.get('t_s', float('nan')):.2f} s "
            f"dV={d.get('dV_mL', float('nan')):.2f} mL p={d.get('p_Pa', float('nan')):.1f} Pa")
    return out


def _make_camera(cc, clock, out: Path):
    from shellgrip.rig.camera import OpenCVCamera, SimulatedCamera

    if cc.kind == "simulated":
        return SimulatedCamera(cc.name, cc.fps, clock).start()
    src = int(cc.source) if cc.source.isdigit() else cc.source
    return OpenCVCamera(src, cc.name, clock, out.with_name(f"{out.stem}_{cc.name}")).start()


def _reference_curve(path: str | None):
    if not path:
        return None
    from shellgrip.sensing.trial import read_trial

    tr = read_trial(path)
    return tr.dV, tr.p


class LivePlotter:
    """The live plot files of a trial: ``<out>_live.png`` and ``<out>_live.html``."""

    def __init__(self, out: Path, cfg: TrialConfig, ref):
        from shellgrip.rig.liveplot import LivePlot

        self.plot = LivePlot(out.with_name(out.stem + "_live.png"), cfg.live_plot_s,
                             title=cfg.name, reference=ref)


def write_result_json(result: TrialResult, path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(result.to_dict(), indent=2, default=str) + "\n")
    return path
