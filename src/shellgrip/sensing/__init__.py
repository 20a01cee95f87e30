"""Sensing: contact, buckling, release and passage from the P-V stream (SPEC section 8).

Offline, on a recorded trial::

    from shellgrip.sensing import read_trial, detect
    trial, ref = read_trial("trial.csv"), read_trial("reference.csv")
    result = detect(trial, ref)            # result.contact / .buckling / .release / .passages
    result.to_dict()                       # the `shellgrip detect --json` object

Online, while the trial runs (same answers, events as soon as they are certain)::

    from shellgrip.sensing import StreamingDetector
    det = StreamingDetector(reference, **params)        # params: DetectorSettings fields
    events = det.update(t_s, dV_m3, p_Pa, phase)        # one sample or a chunk -> new events
    det.events                                          # all events so far
    det.finish()                                        # at the end of the trial

Latencies: contact and release 14 samples (the 30-point centred window's forward half);
passages 250 samples (half the 501-sample baseline median) after the spike, or the end of
the idle phase with the relative insertion/removal rule; buckling when its change point is
certain to 10 samples (about 50-80 samples on the synthetic trials; see docs/sensing.md).

Modules: :mod:`.trial` (the trial file format, :class:`Trial`, reader, writers),
:mod:`.signal` (MATLAB-faithful movmean, window slope, movmedian), :mod:`.reference`
(reference curve aligned by volume), :mod:`.changepoint` (exact penalised optimal
partitioning), :mod:`.detectors` (offline estimators), :mod:`.streaming` (online),
:mod:`.synthetic` (SYNTHETIC trials with ground truth), :mod:`.evaluation`, :mod:`.plot`,
:mod:`.demo`.  Nothing here imports the solvers.
"""

from shellgrip.sensing.detectors import (
    BucklingDetector,
    ContactDetector,
    Detection,
    DetectorSettings,
    Event,
    PassageDetector,
    ReleaseDetector,
    detect,
)
from shellgrip.sensing.reference import ReferenceCurve
from shellgrip.sensing.streaming import StreamingDetector
from shellgrip.sensing.trial import (
    PHASES,
    Trial,
    TrialFileError,
    TrialWriter,
    read_trial,
    write_trial,
)

__all__ = [
    "PHASES", "BucklingDetector", "ContactDetector", "Detection", "DetectorSettings", "Event",
    "PassageDetector", "ReferenceCurve", "ReleaseDetector", "StreamingDetector", "Trial",
    "TrialFileError", "TrialWriter", "detect", "read_trial", "write_trial",
]
