//! The paper's own numbers (Lu, Yuan & Wang 2025, Tables 2 and 3; UAV 2; channels V, φ, θ, ψ),
//! printed beside ours. The paper has no periodic or `none` rows and no trigger counts.

use serde::Serialize;

/// One channel of Table 2 (the core's columns).
pub use dstc_core::metrics::table2::Table2Row;

const fn row(ise: f64, itse: f64, iae: f64, itae: f64, mp: f64, ts: f64) -> Table2Row {
    Table2Row::new(ise, itse, iae, itae, mp, ts)
}

/// One channel of Table 3; `None` where the paper prints nothing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Table3Row {
    pub monitoring: Option<u64>,
    pub reduction_pct: Option<f64>,
    /// The paper's "Avg. Interval" = 25 s / monitoring (s).
    pub avg_interval_s: Option<f64>,
    pub rmse: f64,
}

const DSTCM_T2: [Table2Row; 4] = [
    row(22.7461, 37.4350, 10.5395, 26.0462, 3.0000, 29.953),
    row(26.8479, 33.8825, 9.7870, 18.0662, 4.0000, 30.000),
    row(29.7979, 38.6264, 10.3685, 22.2581, 4.2000, 30.000),
    row(39.1285, 47.5833, 11.6895, 24.2927, 5.0000, 30.000),
];
const DETCM_T2: [Table2Row; 4] = [
    row(22.7127, 39.3849, 11.0861, 36.2532, 3.0000, 29.956),
    row(26.7273, 35.2320, 10.3674, 28.4886, 4.0000, 29.956),
    row(29.6138, 38.9523, 10.8179, 29.5193, 4.2000, 29.956),
    row(39.0405, 50.2561, 12.3466, 35.2379, 5.0000, 29.956),
];
const SETCM_T2: [Table2Row; 4] = [
    row(22.6715, 39.1370, 11.1618, 37.3086, 3.0000, 29.956),
    row(26.6906, 35.3287, 10.4665, 29.9011, 4.0000, 29.956),
    row(29.5657, 38.8609, 10.9284, 31.0335, 4.2000, 29.956),
    row(38.9470, 49.4091, 12.4216, 36.1594, 5.0000, 29.956),
];

/// Table 2 of the paper for `m`, channel order V, φ, θ, ψ.
pub fn table2(m: &str) -> Option<&'static [Table2Row; 4]> {
    match m {
        "dstcm" => Some(&DSTCM_T2),
        "detcm" => Some(&DETCM_T2),
        "setcm" => Some(&SETCM_T2),
        _ => None,
    }
}

/// Table 3 of the paper for `m`, channel order V, roll, pitch, yaw.
pub fn table3(m: &str) -> Option<[Table3Row; 4]> {
    let (mon, red, avg, rmse): ([u64; 4], Option<[f64; 4]>, [f64; 4], [f64; 4]) = match m {
        "dstcm" => (
            [59, 76, 77, 73],
            Some([98.82, 98.48, 98.46, 98.54]),
            [0.424, 0.329, 0.325, 0.342],
            [0.8708, 0.9461, 0.9968, 1.1422],
        ),
        "detcm" => ([5000; 4], None, [0.005; 4], [0.8702, 0.9440, 0.9937, 1.1409]),
        "setcm" => ([5000; 4], None, [0.005; 4], [0.8694, 0.9434, 0.9929, 1.1396]),
        _ => return None,
    };
    Some(std::array::from_fn(|c| Table3Row {
        monitoring: Some(mon[c]),
        reduction_pct: red.map(|r| r[c]),
        avg_interval_s: Some(avg[c]),
        rmse: rmse[c],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's own arithmetic (model.md §11.3): RMSE² × 30 s = ISE, 25 s / monitoring = the
    /// average interval, 1 − monitoring/5000 = the reduction. Catches a mistyped digit.
    #[test]
    fn paper_tables_are_self_consistent() {
        for m in ["dstcm", "detcm", "setcm"] {
            let (t2, t3) = (table2(m).unwrap(), table3(m).unwrap());
            for c in 0..4 {
                let ise = t3[c].rmse * t3[c].rmse * 30.0;
                assert!(
                    (ise - t2[c].ise).abs() / t2[c].ise < 2e-3,
                    "{m} ch {c}: {ise} vs {}",
                    t2[c].ise
                );
                let mon = t3[c].monitoring.unwrap() as f64;
                assert!((25.0 / mon - t3[c].avg_interval_s.unwrap()).abs() < 6e-4, "{m} ch {c}");
                if let Some(r) = t3[c].reduction_pct {
                    assert!((100.0 * (1.0 - mon / 5000.0) - r).abs() < 6e-3, "{m} ch {c}");
                }
            }
        }
        assert!(table2("periodic").is_none() && table3("none").is_none());
    }
}
