"""Online detection gives exactly the offline answers (SPEC section 8), for any chunking."""

import numpy as np
import pytest

from shellgrip.sensing.detectors import detect
from shellgrip.sensing.streaming import StreamingDetector
from shellgrip.sensing.synthetic import synthetic_grasp


def _key(events):
    return sorted(events, key=lambda e: (e.type, e.index))


def _assert_same(online, offline):
    on, off = _key(online), _key(offline)
    assert [(e.type, e.index) for e in on] == [(e.type, e.index) for e in off]
    assert all(a.same_as(b) for a, b in zip(on, off, strict=True))


@pytest.mark.parametrize("seed, settings", [
    (31, {}),
    (32, {"buckling_cost": "mean"}),
    (33, {"insertion_depth_Pa": 50.0, "require_above_first": False}),
])
def test_online_equals_offline_sample_by_sample_and_in_chunks(seed, settings):
    trial, ref, _ = synthetic_grasp(seed)
    offline = detect(trial, ref, **settings)
    assert offline.contact and offline.buckling and offline.release and offline.passages
    # one sample at a time
    det = StreamingDetector(ref, **settings)
    emitted = []
    for i in range(trial.n):
        new = det.update(trial.t[i], trial.dV[i], trial.p[i], trial.phase[i])
        for ev in new:  # an event is emitted when decided, never before its sample
            assert ev.index <= ev.decided_index == i
        emitted.extend(new)
    emitted.extend(det.finish())
    _assert_same(emitted, offline.events)
    assert det.to_dict() == {k: v for k, v in offline.to_dict().items()
                             if k in ("contact", "buckling", "release", "passages")}
    # random chunks
    rng = np.random.default_rng(seed)
    det2 = StreamingDetector(ref, **settings)
    i = 0
    while i < trial.n:
        k = int(rng.integers(1, 400))
        s = slice(i, i + k)
        det2.update(trial.t[s], trial.dV[s], trial.p[s], trial.phase[s])
        i += k
    det2.finish()
    _assert_same(det2.events, offline.events)


def test_documented_latencies():
    trial, ref, _ = synthetic_grasp(34)
    det = StreamingDetector(ref)
    det.update(trial.t, trial.dV, trial.p, trial.phase)
    det.finish()
    # the 30-point centred window decides 14 samples after the key point
    assert det.contact.decided_index - det.contact.index == 14
    assert det.release.decided_index - det.release.index == 14
    # buckling: certain to 4 samples within a few hundred samples (0.1-1 s at 500 Hz)
    assert 0 < det.buckling.decided_index - det.buckling.index < 500
    # passages with the relative kind rule: decided at the end of the idle phase
    # (known with the first sample of the next phase)
    idle_end = [b for ph, a, b in trial.segments() if ph == "idle"][0]
    assert all(p.decided_index == idle_end for p in det.passages)
    # with an absolute depth rule: half the 501-sample baseline window + the spike tail
    det = StreamingDetector(ref, insertion_depth_Pa=50.0, only=("passage",))
    det.update(trial.t, trial.dV, trial.p, trial.phase)
    for p in det.passages:
        assert 250 <= p.decided_index - p.index < 250 + 200


def test_streaming_rejects_bad_samples_clearly():
    _, ref, _ = synthetic_grasp(35)
    det = StreamingDetector(ref)
    det.update(0.0, 0.0, 0.0, "deflate")
    with pytest.raises(ValueError, match="non-finite"):
        det.update(0.1, float("nan"), 0.0, "deflate")
    with pytest.raises(ValueError, match="non-finite"):
        det.update(0.1, 0.0, float("inf"), "deflate")
    with pytest.raises(ValueError, match="does not increase"):
        det.update(0.0, 0.0, 0.0, "deflate")
    with pytest.raises(ValueError, match="phase"):
        det.update(0.2, 0.0, 0.0, "hold")
    with pytest.raises(ValueError, match="differ in length"):
        det.update([0.3, 0.4], [0.0], [0.0, 0.0], "deflate")
    with pytest.raises(ValueError, match="unknown detector"):
        StreamingDetector(ref, only=("touch",))
    det.finish()
    with pytest.raises(ValueError, match="after finish"):
        det.update(1.0, 0.0, 0.0, "idle")
