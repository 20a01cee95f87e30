"""Sensor transfer function, line parser and the reader against the TCP simulator."""

import numpy as np
import pytest

from shellgrip.rig.clock import ManualClock, SimClock
from shellgrip.rig.sensor import (
    LineParser,
    PressureSensor,
    SensorCalibration,
    counts_to_pressure,
    pressure_to_counts,
)
from shellgrip.rig.sensor_sim import SensorSimulator


def test_transfer_function_matches_rig_md_formula():
    # RIG.md: same 5 V rail -> P[kPa] = 5 ADC / 1024 - 1 (datasheet Vout = VS(0.2P + 0.2))
    adc = np.arange(0, 1024)
    assert np.allclose(counts_to_pressure(adc), (5 * adc / 1024 - 1) * 1e3)
    # one count is about 4.9 Pa (RIG.md)
    assert counts_to_pressure(205) - counts_to_pressure(204) == pytest.approx(4.8828, 1e-4)
    # datasheet: 1.0 V at zero pressure -> 204.8 counts; 3.92 kPa -> 4.92 V -> 1007.6 counts
    assert pressure_to_counts(0.0) == 204
    assert pressure_to_counts(3920.0) == 1007


def test_supply_not_equal_reference_and_sign():
    # 4.8 V sensor supply on a 5.0 V ADC reference: Vout(1 kPa) = 4.8 * 0.4 = 1.92 V
    cal = SensorCalibration(supply_V=4.8, adc_ref_V=5.0)
    counts = 1.92 / 5.0 * 1024
    assert counts_to_pressure(counts, cal) == pytest.approx(1000.0)
    p1 = SensorCalibration(gripper_port="P1")
    assert counts_to_pressure(counts_to_pressure_inv(500.0), p1) == pytest.approx(-500.0)
    with pytest.raises(ValueError, match="gripper_port"):
        SensorCalibration(gripper_port="P3")


def counts_to_pressure_inv(p):
    return (0.2 * p / 1e3 + 0.2) * 1024  # exact counts for suction p on P2 (5 V rail)


def test_counts_round_trip_within_one_count():
    p = np.linspace(0, 3800, 300)
    back = counts_to_pressure(pressure_to_counts(p))
    assert np.all((p - back >= -1e-9) & (p - back < 4.9))  # truncation: within 1 count below


def test_parser_skips_partial_first_line_and_counts_faults():
    lp = LineParser()
    data = (b"23,17,300\n"                    # the tail of a line cut by opening the port
            b"# shellgrip_sensor v1\n"
            b"1000,0,204\n1005000,1,205\r\n"  # CR LF tolerated
            b"garbage!!\n"
            b"1010000,3,206\n"                 # seq 2 missing
            b"1015000,4,2000\n"                # counts out of range: malformed
            b"1020000,5,207\n")
    s = lp.feed(data[:30]) + lp.feed(data[30:])  # split mid-line across reads
    assert [x.seq for x in s] == [0, 1, 3, 5]
    assert lp.stats.skipped_partial == 1 and lp.stats.headers == 1
    assert lp.stats.malformed == 2
    assert lp.stats.dropped == 2  # seq 2 and seq 4 (the out-of-range line) are missing
    assert s[1].t_device == pytest.approx(1.005)


def test_parser_keeps_a_header_as_first_line_and_unwraps_counters():
    lp = LineParser()
    w = 2**32
    lines = f"# hdr\n{w - 1000},{w - 1},300\n{4000},0,301\n{9000},1,302\n".encode()
    s = lp.feed(lines)
    assert lp.stats.headers == 1 and lp.stats.skipped_partial == 0
    assert [x.seq for x in s] == [w - 1, w, w + 1]
    assert np.allclose(np.diff([x.t_device for x in s]), [5000e-6, 5000e-6])
    assert lp.stats.dropped == 0 and lp.stats.restarts == 0
    # a board reset: seq goes back to 0
    s2 = lp.feed(b"100,0,300\n5100,1,300\n")
    assert lp.stats.restarts == 1 and s2[1].seq == s2[0].seq + 1


def test_parser_bounds_a_line_without_newline():
    lp = LineParser(skip_first_line=False)
    lp.feed(b"x" * 1000)
    assert lp.stats.malformed == 1
    assert lp.feed(b"\n1,0,300\n")[0].counts == 300


@pytest.fixture
def clock():
    return SimClock(speedup=5.0)


def test_reader_over_socket_autozero_rate_and_noise(clock):
    true_p = 800.0
    sim = SensorSimulator(lambda: true_p if clock.now() > 3.0 else 0.0, clock, rate_hz=200,
                          noise_Pa=3.0, offset_Pa=25.0, seed=3).start()
    try:
        with PressureSensor.open(sim.url, reset_wait_s=0.0, clock=clock) as s:
            s.start()
            off = s.autozero(1.5)
            # the offset is the simulator's 25 Pa minus the truncation bias (~half a count)
            assert off == pytest.approx(25.0 - 2.44, abs=2.0)
            while clock.now() < 3.5:
                s.read()
            got = []
            while clock.now() < 5.5:
                got += s.read()
            t = np.array([x.t_device for x in got])
            rate = (len(t) - 1) / (t[-1] - t[0])
            assert rate == pytest.approx(200.0, rel=0.01)
            p = s.pressure(got)
            assert np.mean(p) == pytest.approx(true_p, abs=3.0)
            assert s.stats.malformed == 0 and s.stats.dropped == 0
            assert any("shellgrip_sensor" in h for h in s.parser.headers)
    finally:
        sim.stop()


def test_reader_counts_garbage_and_drops_without_stopping(clock):
    sim = SensorSimulator(None, clock, rate_hz=400, garbage_prob=0.05, drop_prob=0.02,
                          seed=7).start()
    try:
        with PressureSensor.open(sim.url, reset_wait_s=0.0, clock=clock, rate_hz=400) as s:
            s.start()
            n = 0
            while clock.now() < 3.0:
                n += len(s.read())
            sim.emit_garbage()
            while clock.now() < 4.0:
                n += len(s.read())
        st = s.stats
        assert n > 1000 and st.samples == n
        # every garbage line is malformed; every dropped or garbled sample leaves a seq gap
        assert st.malformed >= sim.n_garbage - 2
        assert st.dropped >= sim.n_dropped
        assert st.dropped <= sim.n_dropped + sim.n_garbage
    finally:
        sim.stop()


def test_a_pressure_jump_keeps_its_time_across_a_stalled_batch():
    # the simulator thread stalls for 4.8 s of clock time while the pressure jumps at
    # 3.0 s: with pressure_along (the twin's path source) the batch's samples jump within
    # max_step_s of 3.0 s; one evaluation per batch spread the jump back over the gap
    clock = ManualClock()
    calls = []

    def along(times):
        calls.append(np.array(times))
        return np.where(np.asarray(times) >= 3.0, 900.0, 100.0)

    cal = SensorCalibration()
    lo, hi = pressure_to_counts(np.array([100.0, 900.0]), cal)
    counts = {}
    for name, source in (("along", dict(pressure_along=along)), ("once", {})):
        sim = SensorSimulator(lambda: 900.0 if clock.now() >= 3.0 else 100.0, clock,
                              rate_hz=200, noise_Pa=0.0, offset_Pa=0.0, calibration=cal,
                              **source)
        tk = sim.evaluation_times(0.0, 4.8)
        clock.t = 4.8  # the stall: the next loop runs 4.8 s of clock time later
        pk = sim._pressures(tk)
        lines = sim._batch(0.0, 4.8, np.r_[0.0, tk], np.r_[100.0, pk]).decode().split()
        t = np.array([int(x.split(",")[0]) for x in lines]) * 1e-6
        counts[name] = np.array([int(x.split(",")[2]) for x in lines])
        assert len(t) == 961  # every 5 ms sample of the 4.8 s
        clock.t = 0.0
    c = counts["along"]
    assert np.all(c[t < 3.0 - 0.05] == lo) and np.all(c[t >= 3.0] == hi)
    # one evaluation for the whole gap: the rise starts at its beginning
    c = counts["once"]
    assert lo < c[np.searchsorted(t, 1.0)] < hi
    assert len(calls) == 1 and len(calls[0]) == 96  # 4.8 s in 50 ms steps, in time order
    with pytest.raises(ValueError, match="max_step_s"):
        SensorSimulator(None, clock, max_step_s=0.0)
