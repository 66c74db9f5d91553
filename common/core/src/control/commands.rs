use serde::{Deserialize, Serialize};

use crate::math;

/// The global command and its derivative at one instant (Assumption 2: known to every UAV,
/// unless a scenario's `[command_estimator]` gives it to leaders only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Commands {
    /// `V_r` (m/s) and `V̇_r` (m/s²).
    pub v_ref_mps: f64,
    pub v_ref_rate_mps2: f64,
    /// `φ_r = [φ, θ, ψ]_r` (deg) and `φ̇_r` (deg/s).
    pub att_ref_deg: [f64; 3],
    pub att_ref_rate_dps: [f64; 3],
}

impl Commands {
    /// The four commands in channel order (velocity, roll, pitch, yaw): m/s, deg.
    pub fn values(&self) -> [f64; 4] {
        let a = self.att_ref_deg;
        [self.v_ref_mps, a[0], a[1], a[2]]
    }

    /// Their rates in channel order: m/s², deg/s.
    pub fn rates(&self) -> [f64; 4] {
        let a = self.att_ref_rate_dps;
        [self.v_ref_rate_mps2, a[0], a[1], a[2]]
    }
}

/// The command profile of a scenario.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum CommandProfile {
    /// The paper's piecewise commands of §10 (continuous; derivative jumps at 6, 7, 15, 17 s;
    /// one-sided derivatives take the left branch at the break points).
    #[default]
    Paper,
    /// Constant speed (m/s) and attitude (deg).
    Constant { v_ref_mps: f64, att_ref_deg: [f64; 3] },
    /// Scripted: one piecewise-linear series of `[t_s, value]` points per channel (times
    /// strictly increasing). Before its first point a series holds the first value, after its
    /// last the last value; the rate is the slope of the segment, the left one at a point.
    Script {
        v_mps: Vec<[f64; 2]>,
        roll_deg: Vec<[f64; 2]>,
        pitch_deg: Vec<[f64; 2]>,
        yaw_deg: Vec<[f64; 2]>,
    },
}

/// The value and slope of the piecewise-linear series `points` at `t`.
fn piecewise_linear(points: &[[f64; 2]], t: f64) -> (f64, f64) {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return (0.0, 0.0);
    };
    if t <= first[0] {
        return (first[1], 0.0);
    }
    if t > last[0] {
        return (last[1], 0.0);
    }
    // The segment (t_i, t_{i+1}] holding t: the left branch at a break point.
    let i = points.partition_point(|p| p[0] < t).max(1);
    let ([t0, v0], [t1, v1]) = (points[i - 1], points[i]);
    let slope = (v1 - v0) / (t1 - t0);
    (v0 + slope * (t - t0), slope)
}

impl CommandProfile {
    #[inline]
    pub fn at(&self, t: f64) -> Commands {
        match self {
            &Self::Constant { v_ref_mps, att_ref_deg } => Commands {
                v_ref_mps,
                v_ref_rate_mps2: 0.0,
                att_ref_deg,
                att_ref_rate_dps: [0.0; 3],
            },
            Self::Script {
                v_mps,
                roll_deg,
                pitch_deg,
                yaw_deg,
            } => {
                let (v, v_dot) = piecewise_linear(v_mps, t);
                let att = [roll_deg, pitch_deg, yaw_deg].map(|s| piecewise_linear(s, t));
                Commands {
                    v_ref_mps: v,
                    v_ref_rate_mps2: v_dot,
                    att_ref_deg: att.map(|a| a.0),
                    att_ref_rate_dps: att.map(|a| a.1),
                }
            }
            Self::Paper => {
                let (v, v_dot) = if t <= 7.0 {
                    (45.0, 0.0)
                } else if t <= 17.0 {
                    let x = math::exp(-2.0 * (t - 7.0));
                    (50.0 - 5.0 * x, 10.0 * x)
                } else {
                    let x = math::exp(-2.0 * (t - 17.0));
                    (55.0 - 5.0 * x, 10.0 * x)
                };
                let (roll, roll_dot) = if t <= 6.0 {
                    (4.0, 0.0)
                } else {
                    let x = 4.0 * math::exp(-(t - 6.0));
                    (x, -x)
                };
                let (pitch, pitch_dot) = if t <= 15.0 {
                    (5.0, 0.0)
                } else {
                    let x = 5.0 * math::exp(-(t - 15.0));
                    (x, -x)
                };
                Commands {
                    v_ref_mps: v,
                    v_ref_rate_mps2: v_dot,
                    att_ref_deg: [roll, pitch, 5.0],
                    att_ref_rate_dps: [roll_dot, pitch_dot, 0.0],
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_commands_are_continuous() {
        let c = CommandProfile::Paper;
        for tb in [6.0, 7.0, 15.0, 17.0] {
            let (a, b) = (c.at(tb), c.at(tb + 1e-9));
            assert!((a.v_ref_mps - b.v_ref_mps).abs() < 1e-7);
            for l in 0..3 {
                assert!((a.att_ref_deg[l] - b.att_ref_deg[l]).abs() < 1e-7);
            }
        }
        assert_eq!(c.at(0.0).att_ref_deg, [4.0, 5.0, 5.0]);
        assert_eq!(c.at(7.0).v_ref_rate_mps2, 0.0);
    }

    #[test]
    fn a_script_interpolates_with_left_slopes() {
        let pts = [[2.0, 45.0], [4.0, 55.0], [6.0, 55.0]];
        assert_eq!(piecewise_linear(&pts, 0.0), (45.0, 0.0));
        assert_eq!(piecewise_linear(&pts, 2.0), (45.0, 0.0));
        assert_eq!(piecewise_linear(&pts, 3.0), (50.0, 5.0));
        // At a break point the slope of the segment that ends there.
        assert_eq!(piecewise_linear(&pts, 4.0), (55.0, 5.0));
        assert_eq!(piecewise_linear(&pts, 5.0), (55.0, 0.0));
        assert_eq!(piecewise_linear(&pts, 9.0), (55.0, 0.0));
        assert_eq!(piecewise_linear(&[[1.0, 3.0]], 7.0), (3.0, 0.0));
        let c = CommandProfile::Script {
            v_mps: pts.to_vec(),
            roll_deg: vec![[0.0, 0.0], [10.0, 20.0]],
            pitch_deg: vec![[0.0, 5.0]],
            yaw_deg: vec![[0.0, 5.0]],
        };
        let at = c.at(3.0);
        assert_eq!((at.v_ref_mps, at.v_ref_rate_mps2), (50.0, 5.0));
        assert_eq!(at.att_ref_deg, [6.0, 5.0, 5.0]);
        assert_eq!(at.att_ref_rate_dps, [2.0, 0.0, 0.0]);
    }
}
