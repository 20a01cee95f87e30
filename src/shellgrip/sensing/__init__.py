"""Sensing: contact, buckling, release and passage from the P-V stream (SPEC section 8).

Modules: :mod:`~shellgrip.sensing.trial` (trial files), more to come.
"""

from shellgrip.sensing.trial import (
    PHASES,
    Trial,
    TrialFileError,
    TrialWriter,
    read_trial,
    write_trial,
)

__all__ = ["PHASES", "Trial", "TrialFileError", "TrialWriter", "read_trial", "write_trial"]
