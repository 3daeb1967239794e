//! Kalman gains (to be written).
