//! Kalman-filter performance index (placeholder, filled below).
