"""``shellgrip rig``: drive the rig (pump, sensor), run simulators, run grasp trials.

    shellgrip rig pump --port URL [--address N] status --json
    shellgrip rig pump --port URL withdraw|infuse --rate 70mL/min --volume 25mL [--wait]
    shellgrip rig pump --port URL stop
    shellgrip rig sensor --port URL [--seconds S] [--out FILE.csv] --json
    shellgrip rig simulate pump --port 5001 | sensor --port 5002 | rig --trial T.toml
    shellgrip rig run TRIAL.toml [--simulate] [--reference] --json
    shellgrip rig template > trial.toml

Ports are device names or pyserial URLs (``/dev/ttyUSB0``, ``COM3``,
``socket://127.0.0.1:5001``).  Quantities take unit suffixes; SI inside.
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import replace
from pathlib import Path

import typer

from shellgrip.cli.common import clean_errors, echo, emit_json, quantity

ML = 1e-6


def _pump_from_ctx(ctx: typer.Context):
    from shellgrip.rig.pump import PHDUltra

    o = ctx.obj
    return PHDUltra.open(o["port"], baudrate=o["baudrate"], address=o["address"],
                         line_ending=o["line_ending"], timeout=o["timeout"])


def _status_dict(pump) -> dict:
    # a status query reports a stall instead of raising (the state field says it)
    old, pump.raise_on_stall = pump.raise_on_stall, False
    try:
        st = pump.status()
        d = st.to_dict()
        d["withdrawn_mL"] = pump.withdrawn_volume() / ML
        d["infused_mL"] = pump.infused_volume() / ML
    finally:
        pump.raise_on_stall = old
    d["delivered_mL"] = d["volume_mL"]
    return d


def register(app: typer.Typer) -> None:
    rig = typer.Typer(help="The rig: syringe pump, pressure sensor, simulators, grasp trials.",
                      no_args_is_help=True)
    app.add_typer(rig, name="rig")

    # -- pump ---------------------------------------------------------------------------
    pump_app = typer.Typer(help="Harvard Apparatus PHD Ultra syringe pump.",
                           no_args_is_help=True)
    rig.add_typer(pump_app, name="pump")

    @pump_app.callback()
    def pump_options(ctx: typer.Context,
                     port: str = typer.Option(..., help="device or URL, e.g. /dev/ttyUSB0, "
                                              "COM3, socket://127.0.0.1:5001"),
                     address: int = typer.Option(0, help="pump address 0-99"),
                     baudrate: int = typer.Option(9600, help="as set on the pump's menu"),
                     line_ending: str = typer.Option("CRLF", help="CRLF or CR"),
                     timeout: float = typer.Option(1.0, help="reply timeout per command, s")):
        """Options shared by the pump commands."""
        le = line_ending.upper()
        if le not in ("CRLF", "CR"):
            raise typer.BadParameter("CRLF or CR", param_hint="--line-ending")
        ctx.obj = {"port": port, "address": address, "baudrate": baudrate,
                   "line_ending": "\r\n" if le == "CRLF" else "\r", "timeout": timeout}

    @pump_app.command("status")
    @clean_errors
    def pump_status(ctx: typer.Context, json: bool = typer.Option(False, "--json")):
        """State, rate and delivered volume (JSON fields: state, rate_mL_min, volume_mL,
        delivered_mL, withdrawn_mL, infused_mL, direction, stalled, ...)."""
        with _pump_from_ctx(ctx) as p:
            d = _status_dict(p)
        if json:
            emit_json(d)
        else:
            echo(f"{d['state']}  {d['direction']}  rate {d['rate_mL_min']:.4g} mL/min  "
                 f"volume {d['volume_mL']:.4g} mL  (withdrawn {d['withdrawn_mL']:.4g}, "
                 f"infused {d['infused_mL']:.4g} mL)")

    def _run_pump(ctx, direction: str, rate: str, volume: str, diameter: str | None,
                  wait: bool, json: bool):
        q = quantity(rate, "flow", "mL/min", "--rate")
        v = quantity(volume, "volume", "mL", "--volume")
        with _pump_from_ctx(ctx) as p:
            if diameter is not None:
                p.set_diameter(quantity(diameter, "length", "mm", "--diameter"))
            p.clear_volumes()
            if direction == "withdraw":
                p.set_withdraw_rate(q)
            else:
                p.set_infuse_rate(q)
            p.set_target_volume(v)
            p.withdraw() if direction == "withdraw" else p.infuse()
            if wait:
                p.wait_until_stopped(timeout=v / q * 1.5 + 10.0, poll_s=0.1)
            d = _status_dict(p)
        d.update({"command": direction, "target_mL": v / ML, "set_rate_mL_min": q / ML * 60,
                  "waited": wait})
        if json:
            emit_json(d)
        else:
            echo(f"{direction} {v / ML:g} mL at {q / ML * 60:g} mL/min: {d['state']}, "
                 f"{d['volume_mL']:.4g} mL so far")

    @pump_app.command("withdraw")
    @clean_errors
    def pump_withdraw(ctx: typer.Context,
                      rate: str = typer.Option(..., help="e.g. 70mL/min"),
                      volume: str = typer.Option(..., help="target volume, e.g. 25mL"),
                      diameter: str = typer.Option(None, help="syringe inner diameter, mm"),
                      wait: bool = typer.Option(False, "--wait", help="until target"),
                      json: bool = typer.Option(False, "--json")):
        """Withdraw (deflate the gripper) to a target volume."""
        _run_pump(ctx, "withdraw", rate, volume, diameter, wait, json)

    @pump_app.command("infuse")
    @clean_errors
    def pump_infuse(ctx: typer.Context,
                    rate: str = typer.Option(..., help="e.g. 70mL/min"),
                    volume: str = typer.Option(..., help="target volume, e.g. 25mL"),
                    diameter: str = typer.Option(None, help="syringe inner diameter, mm"),
                    wait: bool = typer.Option(False, "--wait", help="until target"),
                    json: bool = typer.Option(False, "--json")):
        """Infuse (inflate the gripper) to a target volume."""
        _run_pump(ctx, "infuse", rate, volume, diameter, wait, json)

    @pump_app.command("stop")
    @clean_errors
    def pump_stop(ctx: typer.Context, json: bool = typer.Option(False, "--json")):
        """Stop the pump."""
        with _pump_from_ctx(ctx) as p:
            r = p.stop()
        if json:
            emit_json({"state": r.state, "stopped": True})
        else:
            echo(f"stopped ({r.state})")

    # -- sensor -------------------------------------------------------------------------
    @rig.command("sensor")
    @clean_errors
    def sensor_cmd(port: str = typer.Option(..., help="device or URL of the Arduino"),
                   seconds: float = typer.Option(5.0, help="how long to record, s"),
                   out: Path = typer.Option(None, help="CSV of t_s,seq,adc_raw,p_Pa"),
                   baudrate: int = typer.Option(115200),
                   reset_wait: float = typer.Option(2.0, help="wait after opening, s"),
                   rate: int = typer.Option(200, help="sample rate 100-500 Hz"),
                   supply: float = typer.Option(5.0, help="sensor supply, V"),
                   gripper_port: str = typer.Option("P2", help="P2 (suction) or P1"),
                   autozero: float = typer.Option(0.0, help="autozero first for S s"),
                   json: bool = typer.Option(False, "--json")):
        """Read the pressure stream; print statistics (JSON fields: n_samples, rate_Hz,
        p_mean_Pa, p_std_Pa, p_min_Pa, p_max_Pa, malformed, dropped, headers, out)."""
        import time

        import numpy as np

        from shellgrip.rig.sensor import PressureSensor, SensorCalibration

        cal = SensorCalibration(supply_V=supply, gripper_port=gripper_port)
        samples = []
        with PressureSensor.open(port, baudrate=baudrate, calibration=cal,
                                 reset_wait_s=reset_wait, rate_hz=rate) as s:
            s.start()
            offset = s.autozero(autozero) if autozero > 0 else 0.0
            t_end = time.monotonic() + seconds
            while time.monotonic() < t_end:
                samples += s.read()
            p = s.pressure(samples) if samples else np.zeros(0)
            stats = s.stats.to_dict()
            headers = list(s.parser.headers)
        if out is not None:
            with open(out, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["t_s", "seq", "adc_raw", "p_Pa"])
                t0 = samples[0].t_device if samples else 0.0
                for smp, pv in zip(samples, p, strict=True):
                    w.writerow([repr(smp.t_device - t0), smp.seq, smp.counts, repr(float(pv))])
        t = np.array([x.t_device for x in samples])
        seq = np.array([x.seq for x in samples])
        # the device's rate: sequence numbers per second (lost lines do not bias it)
        res = {"n_samples": len(samples),
               "rate_Hz": float((seq[-1] - seq[0]) / (t[-1] - t[0])) if len(t) > 1 else None,
               "p_mean_Pa": float(np.mean(p)) if len(p) else None,
               "p_std_Pa": float(np.std(p)) if len(p) else None,
               "p_min_Pa": float(np.min(p)) if len(p) else None,
               "p_max_Pa": float(np.max(p)) if len(p) else None,
               "autozero_offset_Pa": offset, **stats, "header": headers,
               "out": str(out) if out else None}
        if json:
            emit_json(res)
        else:
            echo(f"{res['n_samples']} samples at {res['rate_Hz'] or float('nan'):.1f} Hz, "
                 f"p = {res['p_mean_Pa'] or float('nan'):.1f} +- "
                 f"{res['p_std_Pa'] or float('nan'):.1f} Pa; malformed {stats['malformed']}, "
                 f"dropped {stats['dropped']}")

    # -- simulators ---------------------------------------------------------------------
    sim_app = typer.Typer(help="Device simulators on 127.0.0.1 (Ctrl-C to stop).",
                          no_args_is_help=True)
    rig.add_typer(sim_app, name="simulate")

    @sim_app.command("pump")
    @clean_errors
    def sim_pump(port: int = typer.Option(5001), address: int = typer.Option(0),
                 speedup: float = typer.Option(1.0, help="simulated time per wall second"),
                 syringe: str = typer.Option("150mL", help="syringe volume"),
                 start: str = typer.Option("100mL", help="air in the syringe at start")):
        """A PHD Ultra simulator: connect with --port socket://127.0.0.1:PORT."""
        from shellgrip.rig.clock import SimClock
        from shellgrip.rig.pump_sim import PumpSimulator, SyringePumpModel

        model = SyringePumpModel(SimClock(speedup), address=address,
                                 syringe_volume=quantity(syringe, "volume", "mL"),
                                 plunger_start=quantity(start, "volume", "mL"))
        server = PumpSimulator(model, port=port).start()
        echo(f"PHD Ultra simulator on {server.url} (address {address}); Ctrl-C to stop",
             quiet=True)
        server.serve_forever()

    @sim_app.command("sensor")
    @clean_errors
    def sim_sensor(port: int = typer.Option(5002), rate: float = typer.Option(200.0),
                   noise: str = typer.Option("2Pa"), offset: str = typer.Option("15Pa"),
                   pressure: str = typer.Option("0Pa", help="constant suction to report"),
                   garbage_prob: float = typer.Option(0.0),
                   drop_prob: float = typer.Option(0.0),
                   seed: int = typer.Option(0)):
        """A sensor-stream simulator (constant pressure; 'simulate rig' couples a twin)."""
        from shellgrip.rig.sensor_sim import SensorSimulator

        p = quantity(pressure, "pressure", "Pa")
        server = SensorSimulator(lambda: p, rate_hz=rate,
                                 noise_Pa=quantity(noise, "pressure", "Pa"),
                                 offset_Pa=quantity(offset, "pressure", "Pa"),
                                 garbage_prob=garbage_prob, drop_prob=drop_prob, seed=seed,
                                 port=port).start()
        echo(f"sensor simulator on {server.url}; Ctrl-C to stop", quiet=True)
        server.serve_forever()

    @sim_app.command("rig")
    @clean_errors
    def sim_rig(trial: Path = typer.Option(..., exists=True, help="trial TOML ([simulate])"),
                pump_port: int = typer.Option(5001), sensor_port: int = typer.Option(5002),
                reference: bool = typer.Option(False, "--reference", help="no object")):
        """Pump + sensor simulators coupled through the digital twin, on fixed ports, so
        'shellgrip rig run' (without --simulate) can rehearse against them.  The arm of
        the twin stays at its start pose (it is not reachable from another process)."""
        from shellgrip.rig.config import load_config
        from shellgrip.rig.simrig import SimulatedRig

        cfg = load_config(trial)
        # another process runs the trial on the wall clock: no time acceleration here
        cfg = replace(cfg, simulate=replace(cfg.simulate, speedup=1.0))
        sim = SimulatedRig(cfg, with_object=not reference, pump_port=pump_port,
                           sensor_port=sensor_port).start()
        echo(f"pump on {sim.pump_server.url}, sensor on {sim.sensor_server.url}; Ctrl-C "
             "to stop", quiet=True)
        try:
            sim.pump_server.serve_forever()
        finally:
            sim.stop()

    # -- trials -------------------------------------------------------------------------
    @rig.command("run")
    @clean_errors
    def run_cmd(trial: Path = typer.Argument(..., help="trial TOML file"),
                simulate: bool = typer.Option(False, "--simulate",
                                              help="simulators + digital twin, no hardware"),
                reference: bool = typer.Option(False, "--reference",
                                               help="reference run (no object)"),
                out: Path = typer.Option(None, help="override [trial].out"),
                speedup: float = typer.Option(None, help="override [simulate].speedup"),
                json: bool = typer.Option(False, "--json")):
        """Run a grasp trial (JSON fields: out, n_samples, complete, aborted, events,
        ground_truth, sensor_stats, duration_s, files).  Exit code 3 if a safety limit or a
        device error stopped it (the data are kept)."""
        from shellgrip.rig.config import load_config
        from shellgrip.rig.runner import run_trial

        cfg = load_config(trial)
        if out is not None:
            cfg = replace(cfg, out=str(out))
        if speedup is not None:
            if not speedup > 0:
                raise typer.BadParameter("must be > 0", param_hint="--speedup")
            cfg = replace(cfg, simulate=replace(cfg.simulate, speedup=speedup))

        def log(line: str) -> None:
            print(line, file=sys.stderr if json else sys.stdout, flush=True)

        res = run_trial(cfg, simulate=simulate, reference=reference, log=log)
        d = res.to_dict()
        if json:
            emit_json(d)
        else:
            echo(f"{res.n_samples} samples -> {res.path}"
                 + ("" if res.aborted is None else f"  (ABORTED: {res.aborted})"))
            for e in res.events:
                echo(f"  {e['kind']:<9} t = {e.get('t_s', math.nan):7.2f} s  "
                     f"dV = {e.get('dV_mL', math.nan):6.2f} mL  "
                     f"p = {e.get('p_Pa', math.nan):7.1f} Pa")
        if res.aborted is not None:
            raise typer.Exit(3)

    @rig.command("template")
    def template_cmd():
        """Print a complete, commented trial TOML file."""
        from shellgrip.rig.config import TEMPLATE

        sys.stdout.write(TEMPLATE)
