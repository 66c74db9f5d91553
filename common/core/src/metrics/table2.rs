//! The columns of the paper's Table 2 (tracking errors of one channel), as compared with the
//! paper's own values.

use serde::{Deserialize, Serialize};

/// One channel of Table 2: ISE, ITSE, IAE, ITAE, Mp, Ts (s) — m/s or deg. A run's row is
/// the `tracking` part of its [`ChannelMetrics`](super::ChannelMetrics).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Table2Row {
    pub ise: f64,
    pub itse: f64,
    pub iae: f64,
    pub itae: f64,
    /// `max |e_k|`.
    pub mp: f64,
    /// `(k* + 1)Δt`, k* the last index outside the settling band (s).
    pub ts: f64,
}

impl Table2Row {
    /// A row of given values (the paper's tables are constants).
    pub const fn new(ise: f64, itse: f64, iae: f64, itae: f64, mp: f64, ts: f64) -> Self {
        Self {
            ise,
            itse,
            iae,
            itae,
            mp,
            ts,
        }
    }
}
