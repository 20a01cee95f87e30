"""PHD Ultra driver against scripted conversations (PyMeasure style).

Each test scripts the exact bytes the driver must send and the pump's replies; the
ScriptedTransport fails on the first wrong byte and, at the end of the ``with`` block, if
any exchange was left unused.  Reply framing follows RIG.md: ``\\n<value> <units>\\r\\n``
then a prompt (``:`` idle, ``>`` infusing, ``<`` withdrawing, ``*`` stalled, ``T*`` target).
"""

import pytest

from shellgrip.rig.pump import (
    PHDUltra,
    PumpProtocolError,
    PumpStalled,
    PumpTimeout,
    format_rate,
    format_volume,
    parse_rate,
    parse_status,
    parse_volume,
)
from shellgrip.rig.transport import ScriptedTransport, ScriptError

ML = 1e-6
ML_MIN = 1e-6 / 60


def test_set_syringe_rates_target_and_run_crlf():
    script = [
        (b"diameter 28.6\r\n", b"\n:"),
        (b"svolume 100 ml\r\n", b"\n:"),
        (b"wrate 70 ml/min\r\n", b"\n:"),
        (b"tvolume 25 ml\r\n", b"\n:"),
        (b"wrun\r\n", b"\n<"),
        (b"stop\r\n", b"\n:"),
    ]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr)
        p.set_diameter(28.6e-3)
        p.set_syringe_volume(100 * ML)
        p.set_withdraw_rate(70 * ML_MIN)
        p.set_target_volume(25 * ML)
        assert p.withdraw().state == "withdrawing"
        assert p.stop().state == "idle"


def test_cr_only_line_ending_and_address_prefix():
    script = [(b"12:irate 3.2 ul/min\r", b"\n12:"), (b"12:irun\r", b"\n12>")]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr, address=12, line_ending="\r")
        p.set_infuse_rate(3.2e-9 / 60)
        r = p.infuse()
        assert (r.state, r.address) == ("infusing", 12)


def test_reply_from_another_address_is_rejected_and_stop_is_sent():
    script = [(b"3:irun\r\n", b"\n4>"), (b"3:stop\r\n", b"\n3:")]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr, address=3)
        with pytest.raises(PumpProtocolError, match="address 4"):
            p.infuse()


def test_volume_counters_and_rates_read_back():
    script = [
        (b"wvolume\r\n", b"\n12.345 ml\r\n<"),
        (b"ivolume\r\n", b"\n250 ul\r\n:"),
        (b"wrate\r\n", b"\n70 ml/min\r\n:"),
        (b"irate\r\n", b"\n1.5 ml/sec\r\n:"),
        (b"civolume\r\n", b"\n:"),
        (b"cwvolume\r\n", b"\n:"),
        (b"ctvolume\r\n", b"\n:"),
    ]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr)
        assert p.withdrawn_volume() == pytest.approx(12.345 * ML)
        assert p.infused_volume() == pytest.approx(0.25 * ML)
        assert p.withdraw_rate() == pytest.approx(70 * ML_MIN)
        assert p.infuse_rate() == pytest.approx(1.5 * ML)
        p.clear_volumes()
        p.clear_target_volume()


def test_status_parsing_withdrawing_and_target_reached():
    # 70 mL/min = 1.16667e12 fL/s; 12.5 mL = 1.25e13 fL
    script = [
        (b"status\r\n", b"\n1166666666667 10714 12500000000000 w....\r\n<"),
        (b"status\r\n", b"\n1166666666667 21428 25000000000000 w..T.\r\nT*"),
    ]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr)
        s = p.status()
        assert s.state == "withdrawing" and s.running and s.direction == "withdraw"
        assert s.rate == pytest.approx(70 * ML_MIN, rel=1e-9)
        assert s.volume == pytest.approx(12.5 * ML)
        assert s.time == 10714 and not s.stalled and not s.trigger
        s = p.status()
        assert s.state == "target_reached" and not s.running and s.trigger


def test_xon_bytes_and_chunked_reply_are_tolerated():
    class Chunky(ScriptedTransport):
        def read(self, size=1):  # the device trickles one byte at a time
            return super().read(1)

    script = [(b"wvolume\r\n", b"\x11\n1.000 ml\r\n\x11T*")]
    with Chunky(script) as tr:
        assert PHDUltra(tr).withdrawn_volume() == pytest.approx(1 * ML)


def test_timeout_raises_and_sends_stop():
    script = [(b"wrun\r\n", None), (b"stop\r\n", b"\n:")]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr, timeout=0.05)
        with pytest.raises(PumpTimeout, match="no prompt"):
            p.withdraw()


def test_stall_raises_and_sends_stop():
    script = [(b"status\r\n", b"\n0 12 3000000000000000 wS...\r\n*"), (b"stop\r\n", b"\n:")]
    with ScriptedTransport(script) as tr:
        with pytest.raises(PumpStalled, match="stalled"):
            PHDUltra(tr).status()


def test_stall_is_reported_not_raised_when_asked():
    script = [(b"status\r\n", b"\n0 12 3000000000000000 wS...\r\n*")]
    with ScriptedTransport(script) as tr:
        s = PHDUltra(tr).status(raise_on_stall=False)
        assert s.state == "stalled" and s.stalled


def test_error_message_and_garbled_status_raise_protocol_errors():
    script = [
        (b"wrate 70 ml/min\r\n", b"\nArgument error: 70\r\n   Out of range\r\n:"),
        (b"stop\r\n", b"\n:"),
        (b"status\r\n", b"\nhello world\r\n:"),
    ]
    with ScriptedTransport(script) as tr:
        p = PHDUltra(tr)
        with pytest.raises(PumpProtocolError, match="rejected"):
            p.set_withdraw_rate(70 * ML_MIN)
        with pytest.raises(PumpProtocolError, match="three integers"):
            p.status()


def test_keyboard_interrupt_sends_stop():
    class Interrupting(ScriptedTransport):
        def read(self, size=1):
            if self._pos == 1 and not self._rx:  # waiting for the wrun reply
                raise KeyboardInterrupt
            return super().read(size)

    script = [(b"wrun\r\n", None), (b"stop\r\n", b"\n:")]
    with Interrupting(script) as tr:
        with pytest.raises(KeyboardInterrupt):
            PHDUltra(tr).withdraw()


def test_context_manager_stops_on_exception():
    script = [(b"wrun\r\n", b"\n<"), (b"stop\r\n", b"\n:")]
    tr = ScriptedTransport(script)
    with pytest.raises(RuntimeError):
        with PHDUltra(tr) as p:
            p.withdraw()
            raise RuntimeError("user code failed")
    tr.assert_all_used()
    assert tr.closed


def test_scripted_transport_catches_wrong_bytes_and_unused_exchanges():
    tr = ScriptedTransport([(b"irun\r\n", b"\n>")])
    with pytest.raises(ScriptError, match="expected"):
        tr.write(b"wrun\r\n")
    tr = ScriptedTransport([(b"irun\r\n", b"\n>"), (b"stop\r\n", b"\n:")])
    PHDUltra(tr).infuse()
    with pytest.raises(ScriptError, match="unused"):
        tr.assert_all_used()


def test_bad_arguments_are_rejected_before_sending():
    tr = ScriptedTransport([])
    p = PHDUltra(tr)
    with pytest.raises(ValueError, match="diameter"):
        p.set_diameter(80e-3)
    with pytest.raises(ValueError, match="rate"):
        p.set_infuse_rate(-1.0)
    with pytest.raises(ValueError, match="address"):
        PHDUltra(tr, address=100)
    tr.assert_all_used()


@pytest.mark.parametrize("text,si", [("25 ml", 25e-6), ("0.5 ul", 0.5e-9), ("3 nl", 3e-12)])
def test_volume_text_round_trip(text, si):
    assert parse_volume(text) == pytest.approx(si)
    assert parse_volume(format_volume(si)) == pytest.approx(si)


@pytest.mark.parametrize("q", [70 * ML_MIN, 3.2e-9 / 60, 1e-6, 2.5e-12])
def test_rate_text_round_trip(q):
    assert parse_rate(format_rate(q)) == pytest.approx(q, rel=1e-4)


def test_parse_status_time_scale():
    s = parse_status(("1000 5000 2000 i....",), "infusing", time_scale=1e-3)
    assert s.time == pytest.approx(5.0) and s.direction == "infuse"
