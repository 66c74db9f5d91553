//! The columns of the paper's Table 2 (tracking errors of one channel), as compared with the
//! paper's own values.

use serde::Serialize;

use super::ChannelMetrics;

/// One channel of Table 2: ISE, ITSE, IAE, ITAE, Mp, Ts (s) — m/s or deg.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Table2Row {
    pub ise: f64,
    pub itse: f64,
    pub iae: f64,
    pub itae: f64,
    pub mp: f64,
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

impl From<&ChannelMetrics> for Table2Row {
    /// A run's row, from its channel metrics.
    fn from(m: &ChannelMetrics) -> Self {
        Self::new(m.ise, m.itse, m.iae, m.itae, m.mp, m.ts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_takes_the_six_columns_of_the_metrics() {
        let m = ChannelMetrics {
            ise: 1.0,
            itse: 2.0,
            iae: 3.0,
            itae: 4.0,
            mp: 5.0,
            ts: 6.0,
            rmse: 7.0,
            ..ChannelMetrics::default()
        };
        assert_eq!(Table2Row::from(&m), Table2Row::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0));
    }
}
