"""Constants of the calibration: gravity, the richness of the motion, the file format and the
status of a parameter."""

from __future__ import annotations

#: Default magnitude of gravity, m/s^2 (pass your local value for the best gains: the gains
#: scale with it).
GRAVITY = 9.81

#: With ``dynamic="auto"`` the samples in motion are used only when at least this many of them
#: turn fast enough: centripetal acceleration at the RMS radius of the array above 10 times
#: the accelerometer noise at rest (slow turns between static orientations barely determine
#: positions, and a prior then gives better ones).
MIN_RICH_SAMPLES = 200

FILE_FORMAT = "gfimu-calibration"
FILE_VERSION = 1

ESTIMATED = "estimated"
FROM_PRIOR = "from prior"
NOMINAL = "nominal"

#: The kinds of parameter a calibration reports a status for, in words.
PARAMETER_KINDS = {
    "bias": "accelerometer biases",
    "vector": "accelerometer gains and directions",
    "position": "positions",
    "gyro_bias": "gyro biases",
    "gyro_vector": "gyro gains and directions",
    "gyro_time_offset": "gyro time offsets",
}
