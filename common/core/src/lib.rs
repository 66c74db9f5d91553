//! # dstc-core — the functional core of dstc-swarm
//!
//! Everything that computes lives here as plain types and functions with no I/O: the 6-DOF
//! model, the prescribed-time fuzzy controller, the triggering mechanisms, the scenario and the
//! metrics. The protocol roles (`dstc-protocol`) call these pieces in the step order of
//! `docs/model.md` §13; the drivers only move data between them. Section numbers (§) refer to
//! `docs/model.md`; paper equations are written (P15).
//!
//! Units: the plant is SI with radians (§1.1); the velocity layer is m/s (§1.2); the attitude
//! layer — errors, performance functions, boundaries, gains `F`, rate errors — is in degrees and
//! deg/s (§1.3).

pub mod control;
pub mod fuzzy;
pub mod math;
pub mod metrics;
pub mod model;
pub mod perf;
pub mod scenario;
pub mod sim;
pub mod trigger;
pub mod tuning;

/// Degrees per radian.
pub const R2D: f64 = 180.0 / std::f64::consts::PI;
/// Radians per degree.
pub const D2R: f64 = std::f64::consts::PI / 180.0;

/// The four triggered channels of one UAV, in the order used everywhere (arrays, CSV, JSON).
pub const CHANNELS: [&str; 4] = ["velocity", "roll", "pitch", "yaw"];

/// `sgn` with `sgn(0) = 0` (the notation of docs/model.md).
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
