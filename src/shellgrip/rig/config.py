"""Trial configuration: a TOML file read into frozen dataclasses (SI units inside).

Quantities in the file carry their units as strings (``"25mL"``, ``"70mL/min"``, ``"5s"``,
``"28.6mm"``, ``"3.8kPa"``) or are bare numbers in the unit named in the key's comment of
``examples/rig_trial.toml``; poses are ``[x, y, z, Rx, Ry, Rz]`` in metres and radians
(the UR convention).  Every error names the file, the key and what is expected.

Sections: ``[trial]`` (name, out, reference_trial), ``[pump]``, ``[sensor]``,
``[system]`` (gas volumes for the compressibility correction), ``[[step]]`` (the timed
sequence: ``deflate``/``inflate`` with volume and rate, ``idle`` with a duration; each may
carry ``arm = [{pose = "press", at = "2s"}]``), ``[arm]`` with ``[arm.poses]``,
``[safety]``, ``[[camera]]``, ``[simulate]`` (digital twin and simulator settings, used
with ``--simulate``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from shellgrip.units import UnitError, parse_quantity

ML = 1e-6
ML_MIN = 1e-6 / 60


class ConfigError(ValueError):
    """A bad trial file: the message names the file and key."""


def _q(table: dict, key: str, kind: str, default, unit: str, where: str):
    if key not in table:
        return default
    v = table[key]
    if isinstance(v, bool):
        raise ConfigError(f"{where}.{key}: expected a {kind} (e.g. '{unit}'), got {v!r}")
    try:
        return parse_quantity(v, kind, default_unit=unit)
    except UnitError as exc:
        raise ConfigError(f"{where}.{key}: {exc}") from None


def _get(table: dict, key: str, typ, default, where: str):
    if key not in table:
        return default
    v = table[key]
    if typ is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if not isinstance(v, typ) or (typ is int and isinstance(v, bool)):
        raise ConfigError(f"{where}.{key}: expected {typ.__name__}, got {v!r}")
    return v


def _check_keys(table: dict, allowed: set, where: str) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: "
                          f"{sorted(allowed)}")


@dataclass(frozen=True)
class PumpConfig:
    """PHD Ultra connection and syringe (SI)."""

    port: str = "socket://127.0.0.1:5001"
    address: int = 0
    baudrate: int = 9600
    line_ending: str = "\r\n"
    xonxoff: bool = False
    diameter: float = 26.7e-3         # m; look up your syringe (a 60 mL BD is ~26.7 mm)
    syringe_volume: float = 150e-6    # m^3, nominal
    timeout: float = 1.0              # s per command
    poll_s: float = 0.1               # s between status polls
    status_time_scale: float = 1.0


@dataclass(frozen=True)
class SensorConfig:
    """Arduino sensor connection and calibration."""

    port: str = "socket://127.0.0.1:5002"
    baudrate: int = 115200
    reset_wait_s: float = 2.0
    rate_hz: int = 200
    supply_V: float = 5.0
    adc_ref_V: float = 5.0
    gripper_port: str = "P2"
    autozero_s: float = 1.0


@dataclass(frozen=True)
class SystemConfig:
    """Gas volumes for the compressibility correction (m^3) and the atmosphere (Pa)."""

    syringe_start: float = 100e-6
    tubes: float = 5e-6
    cavity: float | None = None  # None: from the default GripperDesign
    p_atm: float = 101325.0

    @property
    def cavity_volume(self) -> float:
        if self.cavity is not None:
            return self.cavity
        from shellgrip.design import GripperDesign

        return GripperDesign().cavity_volume

    @property
    def V0_system(self) -> float:
        return self.syringe_start + self.tubes + self.cavity_volume


@dataclass(frozen=True)
class ArmMove:
    """Move to the named pose ``at`` seconds after the step starts."""

    pose: str
    at: float = 0.0


@dataclass(frozen=True)
class Step:
    """One step of the timed sequence.

    ``action`` is ``deflate`` (syringe withdraws ``volume`` at ``rate``), ``inflate``
    (infuses), or ``idle`` (pump stopped for ``duration`` s).
    """

    action: str
    volume: float = 0.0
    rate: float = 0.0
    duration: float = 0.0
    arm: tuple[ArmMove, ...] = ()

    @property
    def phase(self) -> str:
        return self.action

    @property
    def nominal_duration(self) -> float:
        return self.duration if self.action == "idle" else self.volume / self.rate


@dataclass(frozen=True)
class ArmConfig:
    """Arm kind (``none``, ``simulated``, ``ur``), connection, limits and named poses."""

    kind: str = "none"
    host: str = ""
    speed: float = 0.02
    acceleration: float = 0.5
    max_speed: float = 0.25
    max_acceleration: float = 1.2
    start: str | None = None
    poses: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SafetyConfig:
    """Limits that stop pump and arm (data are kept)."""

    max_deflated: float = 30e-6    # m^3 net withdrawn
    p_min: float = -1000.0         # Pa (suction convention: negative = over-inflation)
    p_max: float = 3800.0          # Pa (the sensor saturates at 3.92 kPa)
    timeout: float = 600.0         # s of trial time


@dataclass(frozen=True)
class CameraConfig:
    name: str = "front"
    kind: str = "simulated"   # simulated | opencv
    source: str = "0"
    fps: float = 30.0


@dataclass(frozen=True)
class SimulateConfig:
    """Settings of the simulators and the digital twin (``--simulate``)."""

    speedup: float = 1.0
    curve: str | None = None        # P-V CSV (dVbar,P_Pa); None: solver, else illustrative
    use_solver: bool = False
    object_radius: float = 0.015
    object_top_z: float = 0.0
    hold_stiffness: float = 1e7     # Pa/m^3 (10 Pa/mL)
    touch_gap: float = 2e-6         # m^3
    film_offset: float = 0.0
    noise_Pa: float = 2.0
    offset_Pa: float = 15.0
    garbage_prob: float = 0.0
    drop_prob: float = 0.0
    stall_pressure: float | None = 3900.0
    seed: int = 0
    pump_silent_at: float | None = None  # fault injection: pump stops answering at t (s)
    sensor_garbage_at: float | None = None  # fault injection: garbage burst at t (s)
    sensor_dead_at: float | None = None  # fault injection: sensor connection closes at t


@dataclass(frozen=True)
class TrialConfig:
    """A whole trial."""

    name: str = "trial"
    out: str = "trial.csv"
    reference_trial: str | None = None
    pump: PumpConfig = PumpConfig()
    sensor: SensorConfig = SensorConfig()
    system: SystemConfig = SystemConfig()
    steps: tuple[Step, ...] = ()
    arm: ArmConfig = ArmConfig()
    safety: SafetyConfig = SafetyConfig()
    cameras: tuple[CameraConfig, ...] = ()
    simulate: SimulateConfig = SimulateConfig()
    live_plot_s: float = 2.0
    source: str = ""

    def replace(self, **kw) -> TrialConfig:
        return replace(self, **kw)


def _pose(v, where: str) -> tuple[float, ...]:
    if not (isinstance(v, list) and len(v) == 6 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise ConfigError(f"{where}: a pose is [x, y, z, Rx, Ry, Rz] in m and rad, got {v!r}")
    if not all(math.isfinite(float(x)) for x in v):
        raise ConfigError(f"{where}: pose values must be finite, got {v!r}")
    return tuple(float(x) for x in v)


def parse_config(data: dict, source: str = "<toml>", base_dir: Path | None = None
                 ) -> TrialConfig:
    """Build a :class:`TrialConfig` from parsed TOML ``data``; paths are relative to
    ``base_dir``."""
    base = base_dir or Path(".")
    top = {"trial", "pump", "sensor", "system", "step", "arm", "safety", "camera", "simulate"}
    _check_keys(data, top, source)
    w = f"{source}: [trial]"
    t = data.get("trial", {})
    _check_keys(t, {"name", "out", "reference_trial", "live_plot_s"}, w)
    name = _get(t, "name", str, "trial", w)
    out = str(base / _get(t, "out", str, f"{name}.csv", w))
    ref = _get(t, "reference_trial", str, None, w)
    ref = str(base / ref) if ref else None
    live = _q(t, "live_plot_s", "time", 2.0, "s", w)

    w = f"{source}: [pump]"
    p = data.get("pump", {})
    _check_keys(p, {"port", "address", "baudrate", "line_ending", "xonxoff", "diameter",
                    "syringe_volume", "timeout", "poll", "status_time_scale"}, w)
    le = _get(p, "line_ending", str, "CRLF", w).upper()
    if le not in ("CRLF", "CR"):
        raise ConfigError(f"{w}.line_ending: 'CRLF' or 'CR', got {le!r}")
    pump = PumpConfig(
        port=_get(p, "port", str, PumpConfig.port, w),
        address=_get(p, "address", int, 0, w),
        baudrate=_get(p, "baudrate", int, 9600, w),
        line_ending="\r\n" if le == "CRLF" else "\r",
        xonxoff=_get(p, "xonxoff", bool, False, w),
        diameter=_q(p, "diameter", "length", PumpConfig.diameter, "mm", w),
        syringe_volume=_q(p, "syringe_volume", "volume", PumpConfig.syringe_volume, "mL", w),
        timeout=_q(p, "timeout", "time", 1.0, "s", w),
        poll_s=_q(p, "poll", "time", 0.1, "s", w),
        status_time_scale=_get(p, "status_time_scale", float, 1.0, w))

    w = f"{source}: [sensor]"
    s = data.get("sensor", {})
    _check_keys(s, {"port", "baudrate", "reset_wait", "rate", "supply_V", "adc_ref_V",
                    "gripper_port", "autozero"}, w)
    sensor = SensorConfig(
        port=_get(s, "port", str, SensorConfig.port, w),
        baudrate=_get(s, "baudrate", int, 115200, w),
        reset_wait_s=_q(s, "reset_wait", "time", 2.0, "s", w),
        rate_hz=int(_q(s, "rate", "frequency", 200.0, "Hz", w)),
        supply_V=_get(s, "supply_V", float, 5.0, w),
        adc_ref_V=_get(s, "adc_ref_V", float, 5.0, w),
        gripper_port=_get(s, "gripper_port", str, "P2", w),
        autozero_s=_q(s, "autozero", "time", 1.0, "s", w))
    if sensor.rate_hz not in (100, 200, 300, 400, 500):
        raise ConfigError(f"{w}.rate: 100, 200, 300, 400 or 500 Hz, got {sensor.rate_hz}")
    if sensor.gripper_port not in ("P1", "P2"):
        raise ConfigError(f"{w}.gripper_port: 'P1' or 'P2', got {sensor.gripper_port!r}")

    w = f"{source}: [system]"
    y = data.get("system", {})
    _check_keys(y, {"syringe_start", "tubes", "cavity", "p_atm"}, w)
    system = SystemConfig(
        syringe_start=_q(y, "syringe_start", "volume", 100e-6, "mL", w),
        tubes=_q(y, "tubes", "volume", 5e-6, "mL", w),
        cavity=_q(y, "cavity", "volume", None, "mL", w),
        p_atm=_q(y, "p_atm", "pressure", 101325.0, "Pa", w))
    if system.syringe_start > pump.syringe_volume:
        raise ConfigError(f"{source}: [system].syringe_start ({system.syringe_start / ML:g} mL) "
                          f"exceeds [pump].syringe_volume ({pump.syringe_volume / ML:g} mL)")

    w = f"{source}: [arm]"
    a = data.get("arm", {})
    _check_keys(a, {"kind", "host", "speed", "acceleration", "max_speed", "max_acceleration",
                    "start", "poses"}, w)
    poses = {k: _pose(v, f"{w}.poses.{k}") for k, v in a.get("poses", {}).items()}
    arm = ArmConfig(
        kind=_get(a, "kind", str, "none", w),
        host=_get(a, "host", str, "", w),
        speed=_q(a, "speed", "speed", 0.02, "m/s", w),
        acceleration=_get(a, "acceleration", float, 0.5, w),
        max_speed=_q(a, "max_speed", "speed", 0.25, "m/s", w),
        max_acceleration=_get(a, "max_acceleration", float, 1.2, w),
        start=_get(a, "start", str, None, w), poses=poses)
    if arm.kind not in ("none", "simulated", "ur"):
        raise ConfigError(f"{w}.kind: 'none', 'simulated' or 'ur', got {arm.kind!r}")
    if arm.start is not None and arm.start not in poses:
        raise ConfigError(f"{w}.start: pose {arm.start!r} is not in [arm.poses] "
                          f"({sorted(poses)})")

    steps = []
    for i, st in enumerate(data.get("step", [])):
        w = f"{source}: [[step]] #{i + 1}"
        _check_keys(st, {"action", "volume", "rate", "duration", "arm"}, w)
        act = _get(st, "action", str, "", w)
        if act not in ("deflate", "idle", "inflate"):
            raise ConfigError(f"{w}.action: 'deflate', 'idle' or 'inflate', got {act!r}")
        moves = []
        for j, m in enumerate(st.get("arm", [])):
            wm = f"{w}.arm[{j}]"
            if not isinstance(m, dict):
                raise ConfigError(f"{wm}: expected {{pose = 'name', at = '2s'}}")
            _check_keys(m, {"pose", "at"}, wm)
            pose = _get(m, "pose", str, "", wm)
            if pose not in poses:
                raise ConfigError(f"{wm}.pose: {pose!r} is not in [arm.poses] ({sorted(poses)})")
            moves.append(ArmMove(pose, _q(m, "at", "time", 0.0, "s", wm)))
        if act == "idle":
            d = _q(st, "duration", "time", None, "s", w)
            if d is None or d <= 0:
                raise ConfigError(f"{w}: an idle step needs duration > 0 (e.g. '5s')")
            steps.append(Step(act, duration=d, arm=tuple(moves)))
        else:
            v = _q(st, "volume", "volume", None, "mL", w)
            r = _q(st, "rate", "flow", None, "mL/min", w)
            if v is None or r is None or v <= 0 or r <= 0:
                raise ConfigError(f"{w}: a {act} step needs volume > 0 and rate > 0 "
                                  "(e.g. volume = '25mL', rate = '70mL/min')")
            steps.append(Step(act, volume=v, rate=r, arm=tuple(moves)))
    if not steps:
        raise ConfigError(f"{source}: no [[step]]; a trial needs a timed sequence, e.g. "
                          "deflate 25 mL at 70 mL/min, idle 5 s, inflate 25 mL")

    w = f"{source}: [safety]"
    sf = data.get("safety", {})
    _check_keys(sf, {"max_deflated", "p_min", "p_max", "timeout"}, w)
    safety = SafetyConfig(
        max_deflated=_q(sf, "max_deflated", "volume", 30e-6, "mL", w),
        p_min=_q(sf, "p_min", "pressure", -1000.0, "Pa", w),
        p_max=_q(sf, "p_max", "pressure", 3800.0, "Pa", w),
        timeout=_q(sf, "timeout", "time", 600.0, "s", w))
    net = 0.0
    for st in steps:
        net += st.volume if st.action == "deflate" else -st.volume
        if system.syringe_start + net > pump.syringe_volume + 1e-12:
            raise ConfigError(f"{source}: the syringe would hold "
                              f"{(system.syringe_start + net) / ML:g} mL, more than its "
                              f"{pump.syringe_volume / ML:g} mL ([pump].syringe_volume); "
                              "start with less air ([system].syringe_start)")
        if net > safety.max_deflated + 1e-12:
            raise ConfigError(f"{source}: the sequence deflates {net / ML:g} mL net, more than "
                              f"[safety].max_deflated = {safety.max_deflated / ML:g} mL")
    cams = []
    for i, c in enumerate(data.get("camera", [])):
        w = f"{source}: [[camera]] #{i + 1}"
        _check_keys(c, {"name", "kind", "source", "fps"}, w)
        cam = CameraConfig(_get(c, "name", str, f"cam{i}", w), _get(c, "kind", str,
                           "simulated", w), str(c.get("source", "0")),
                           _q(c, "fps", "frequency", 30.0, "Hz", w))
        if cam.kind not in ("simulated", "opencv"):
            raise ConfigError(f"{w}.kind: 'simulated' or 'opencv', got {cam.kind!r}")
        cams.append(cam)

    w = f"{source}: [simulate]"
    m = data.get("simulate", {})
    _check_keys(m, {"speedup", "curve", "use_solver", "object_radius", "object_top_z",
                    "hold_stiffness", "touch_gap", "film_offset", "noise", "offset", "garbage_prob",
                    "drop_prob", "stall_pressure", "seed", "pump_silent_at",
                    "sensor_garbage_at", "sensor_dead_at"}, w)
    curve = _get(m, "curve", str, None, w)
    sim = SimulateConfig(
        speedup=_get(m, "speedup", float, 1.0, w),
        curve=str(base / curve) if curve else None,
        use_solver=_get(m, "use_solver", bool, False, w),
        object_radius=_q(m, "object_radius", "length", 0.015, "mm", w),
        object_top_z=_q(m, "object_top_z", "length", 0.0, "m", w),
        hold_stiffness=_get(m, "hold_stiffness", float, 10.0, w) * 1e6,  # Pa/mL in the file
        touch_gap=_q(m, "touch_gap", "volume", 2e-6, "mL", w),
        film_offset=_q(m, "film_offset", "length", 0.0, "m", w),
        noise_Pa=_q(m, "noise", "pressure", 2.0, "Pa", w),
        offset_Pa=_q(m, "offset", "pressure", 15.0, "Pa", w),
        garbage_prob=_get(m, "garbage_prob", float, 0.0, w),
        drop_prob=_get(m, "drop_prob", float, 0.0, w),
        stall_pressure=_q(m, "stall_pressure", "pressure", 3900.0, "Pa", w),
        seed=_get(m, "seed", int, 0, w),
        pump_silent_at=_q(m, "pump_silent_at", "time", None, "s", w),
        sensor_garbage_at=_q(m, "sensor_garbage_at", "time", None, "s", w),
        sensor_dead_at=_q(m, "sensor_dead_at", "time", None, "s", w))
    if not sim.speedup > 0:
        raise ConfigError(f"{w}.speedup must be > 0, got {sim.speedup}")
    return TrialConfig(name=name, out=out, reference_trial=ref, pump=pump, sensor=sensor,
                       system=system, steps=tuple(steps), arm=arm, safety=safety,
                       cameras=tuple(cams), simulate=sim, live_plot_s=live, source=source)


def load_config(path) -> TrialConfig:
    """Read a trial TOML file (paths inside are relative to the file's folder)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise OSError(f"cannot read trial file {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML ({exc})") from None
    return parse_config(data, str(path), path.parent)


#: a complete, commented trial file; ``shellgrip rig template`` prints it
TEMPLATE = '''\
# shellgrip grasp trial (TOML). Quantities carry units as strings: "25mL", "70mL/min".
# Poses are [x, y, z, Rx, Ry, Rz] in metres and radians (Universal Robots convention).

[trial]
name = "grasp-sphere-01"
out = "trials/grasp-sphere-01.csv"         # relative to this file
# reference_trial = "trials/reference.csv"  # empty-gripper run: enables live key points
live_plot_s = "2s"                          # live PNG + HTML re-render period (0 = off)

[pump]                                      # Harvard Apparatus PHD Ultra
port = "/dev/ttyUSB0"                       # or COM3, socket://127.0.0.1:5001
address = 0
baudrate = 9600
line_ending = "CRLF"                        # or "CR"
diameter = "26.7mm"                         # syringe inner diameter: check the syringe
syringe_volume = "150mL"
poll = "0.1s"

[sensor]                                    # Arduino UNO + MPXV5004DP
port = "/dev/ttyACM0"
baudrate = 115200
reset_wait = "2s"                           # the UNO resets when the port opens
rate = "200Hz"
supply_V = 5.0
adc_ref_V = 5.0
gripper_port = "P2"                         # suction on P2: reading is the suction
autozero = "1s"

[system]                                    # gas volumes for the Boyle correction
syringe_start = "100mL"                     # air in the syringe at the start
tubes = "5mL"
# cavity = "32.7mL"                         # default: the default GripperDesign

[arm]
kind = "simulated"                          # none | simulated | ur
host = "192.168.1.10"                       # UR controller (kind = "ur")
speed = "3mm/s"
acceleration = 0.5                          # m/s^2
start = "above"
[arm.poses]
above = [0.0, -0.3, 0.006, 0.0, 3.14159, 0.0]
press = [0.0, -0.3, -0.005, 0.0, 3.14159, 0.0]
lift  = [0.0, -0.3, 0.030, 0.0, 3.14159, 0.0]

[[step]]
action = "deflate"
volume = "25mL"
rate = "70mL/min"
arm = [{pose = "press", at = "0s"}]

[[step]]
action = "idle"
duration = "5s"
arm = [{pose = "lift", at = "0.5s"}]

[[step]]
action = "inflate"
volume = "25mL"
rate = "70mL/min"

[safety]
max_deflated = "30mL"
p_min = "-1kPa"
p_max = "3.8kPa"
timeout = "120s"

# [[camera]]
# name = "front"
# kind = "opencv"                           # or "simulated"
# source = "0"
# fps = "30Hz"

[simulate]                                  # used with --simulate only
speedup = 4.0
# curve = "pv.csv"                          # dVbar,P_Pa from 'shellgrip deflate --out'
object_radius = "15mm"
object_top_z = "0m"                         # film touches the object at TCP z = 0
noise = "2Pa"
offset = "15Pa"
garbage_prob = 0.001
seed = 1
'''
