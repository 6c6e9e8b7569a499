"""Recordings of accelerometer arrays: the :class:`ArrayRecording` container and readers.

Units and frames (everywhere in a recording): time ``t`` in s, accelerometer samples in m/s^2,
gyro samples in rad/s, positions in m, all vectors in the array frame of the recording's
layout. NaN is a missing sample; ``|value| >= accel_range`` (``gyro_range``) is a saturated
one. Files: :meth:`ArrayRecording.save` / :meth:`ArrayRecording.load` (``.npz``, loss-free) and
:meth:`ArrayRecording.to_csv` / :meth:`ArrayRecording.from_csv` (documented columns). The phases
of a recording (:func:`static_intervals`, :func:`dynamic_phase`) are in :mod:`gfimu.io.phases`.

Example
-------
>>> import numpy as np, gfimu
>>> lay = gfimu.Layout(np.zeros((3, 3)), np.eye(3))
>>> rec = gfimu.io.ArrayRecording(t=np.arange(4) / 100, accel=np.zeros((4, 3)), layout=lay)
>>> rec.n, rec.fs
(4, 100.0)
"""

from gfimu.io.mimu4444 import mimu4444_layout, read_mimu4444, write_mimu4444_packet
from gfimu.io.phases import dynamic_phase, static_intervals
from gfimu.io.recording import ArrayRecording

__all__ = [
    "ArrayRecording",
    "dynamic_phase",
    "mimu4444_layout",
    "read_mimu4444",
    "static_intervals",
    "write_mimu4444_packet",
]
