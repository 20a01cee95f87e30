"""The real PHD Ultra driver against the TCP simulator (real sockets, ephemeral ports)."""

import pytest

from shellgrip.rig.clock import SimClock
from shellgrip.rig.pump import PHDUltra, PumpStalled, PumpTimeout
from shellgrip.rig.pump_sim import PumpSimulator, SyringePumpModel

ML = 1e-6
ML_MIN = 1e-6 / 60


@pytest.fixture
def sim():
    clock = SimClock(speedup=20.0)
    s = PumpSimulator(SyringePumpModel(clock, plunger_start=100 * ML)).start()
    yield s
    s.stop()


def test_withdraw_to_target_over_socket(sim):
    with PHDUltra.open(sim.url, timeout=1.0) as p:
        p.set_diameter(28.6e-3)
        p.set_syringe_volume(150 * ML)
        p.set_withdraw_rate(70 * ML_MIN)
        p.set_target_volume(2 * ML)
        p.clear_volumes()
        assert p.diameter() == pytest.approx(28.6e-3)
        assert p.withdraw().state == "withdrawing"
        clock = sim.model.clock
        t0 = clock.now()
        st = p.wait_until_stopped(timeout=5.0, poll_s=0.02)
        # 2 mL at 70 mL/min takes 1.714 s of pump time (SimClock x20 -> ~86 ms of wall
        # time); noticed by the next poll, later on a loaded machine, never earlier
        elapsed = clock.now() - t0
        assert st.state == "target_reached"
        assert 2 / 70 * 60 - 0.05 <= elapsed < 2 / 70 * 60 + 3.0
        assert p.withdrawn_volume() == pytest.approx(2 * ML, rel=1e-4)
        assert st.volume == pytest.approx(2 * ML, rel=1e-4)
        assert sim.model.net_withdrawn() == pytest.approx(2 * ML, rel=1e-9)


def test_volume_advances_with_time_at_the_set_rate(sim):
    with PHDUltra.open(sim.url) as p:
        p.set_infuse_rate(60 * ML_MIN)  # 1 mL/s of pump time
        p.clear_target_volume()
        p.clear_volumes()
        clock = sim.model.clock
        p.infuse()
        t0 = clock.now()
        clock.sleep(4.0)
        v = p.infused_volume()
        t1 = clock.now()
        p.stop()
        # the volume was read between t0 and t1: bounds from the rate (1 mL/s)
        assert 0.9 * (4.0) * ML <= v <= (t1 - t0 + 0.3) * ML
        assert p.status().state == "idle"


def test_address_and_cr_only_over_socket():
    clock = SimClock(10.0)
    with PumpSimulator(SyringePumpModel(clock, address=7)) as sim:
        with PHDUltra.open(sim.url, address=7, line_ending="\r") as p:
            assert "PHD ULTRA" in p.version()
            assert p.status().state == "idle"
        # a driver for another address gets no reply: a timeout, never a wrong pump moving
        with PHDUltra.open(sim.url, address=3, timeout=0.2) as q:
            with pytest.raises(PumpTimeout):
                q.withdraw()
        assert sim.model.state == "idle"


def test_stall_on_over_pressure(sim):
    pressure = {"p": 0.0}
    sim.model.pressure_source = lambda: pressure["p"]
    sim.model.stall_pressure = 3000.0
    with PHDUltra.open(sim.url) as p:
        p.set_withdraw_rate(70 * ML_MIN)
        p.withdraw()
        pressure["p"] = 5000.0
        with pytest.raises(PumpStalled):
            p.wait_until_stopped(timeout=2.0, poll_s=0.01)
        # the driver sent stop after the stall: the pump is idle again
        assert sim.model.state == "idle"
        assert sim.model.log[-1] == "stop"


def test_unknown_command_is_a_protocol_error(sim):
    from shellgrip.rig.pump import PumpProtocolError

    with PHDUltra.open(sim.url) as p:
        with pytest.raises(PumpProtocolError, match="Unknown command"):
            p.command("frobnicate")
        with pytest.raises(PumpProtocolError, match="Out of range"):
            p.command("diameter", "99")


def test_silent_pump_times_out_quickly(sim):
    with PHDUltra.open(sim.url, timeout=0.2) as p:
        p.withdraw()
        sim.go_silent()
        with pytest.raises(PumpTimeout):
            p.status()
