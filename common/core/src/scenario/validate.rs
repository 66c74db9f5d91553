//! Validation of a scenario's fields (model.md §10), one step per part of the description;
//! every error names the offending field.

use super::{invalid, Scenario, ScenarioError, MAX_AGENTS, MAX_DELAY_STEPS};
use crate::control::{CommandProfile, ControllerParams};
use crate::model::{Disturbance, FixedWingParams};
use crate::perf::ChannelParams;

impl Scenario {
    /// Checks every field, in the order the errors are reported; returns the number of
    /// steps `round(t_end / dt)`.
    pub(super) fn validate(&self) -> Result<f64, ScenarioError> {
        let steps = self.validate_run()?;
        validate_controller(&self.controller)?;
        validate_airframe(&self.airframe)?;
        self.validate_disturbances()?;
        self.validate_commands()?;
        check_fields(
            "metrics",
            &[
                ("window_s", self.metrics.window_s),
                ("settle_band", self.metrics.settle_band),
            ],
            positive_finite,
        )?;
        self.recording.validate(self.agents)?;
        Ok(steps)
    }

    /// The run's size and clock: `agents`, `dt`, `t_end`, the delay and the drop
    /// probability of the broadcasts. Returns the number of steps.
    fn validate_run(&self) -> Result<f64, ScenarioError> {
        let n = self.agents;
        if !(1..=MAX_AGENTS).contains(&n) {
            return Err(invalid("agents", format!("must be in 1..={MAX_AGENTS} (got {n})")));
        }
        positive_finite("dt", self.dt)?;
        positive_finite("t_end", self.t_end)?;
        if self.dt > self.t_end {
            return Err(invalid(
                "dt",
                format!("must not exceed t_end (dt = {}, t_end = {})", self.dt, self.t_end),
            ));
        }
        let steps = (self.t_end / self.dt).round();
        if steps > 1e9 {
            return Err(invalid("t_end", format!("t_end / dt = {steps} steps is too many")));
        }
        // Each agent's inbox holds the broadcasts in flight, so the delay sizes it.
        if self.comm_delay_steps > MAX_DELAY_STEPS || self.comm_delay_steps as f64 > steps {
            return Err(invalid(
                "comm_delay_steps",
                format!(
                    "must be at most {MAX_DELAY_STEPS} and at most the run's {steps} steps (got {})",
                    self.comm_delay_steps
                ),
            ));
        }
        if !(0.0..1.0).contains(&self.comm_drop_prob) {
            return Err(invalid(
                "comm_drop_prob",
                format!("must be in [0, 1) (got {})", self.comm_drop_prob),
            ));
        }
        // After the numbers: a run's name may be made of them (`paper-t1e300s`), and a bad
        // number is the error to report, not the name it makes.
        self.validate_name()?;
        Ok(steps)
    }

    /// Every disturbance names a UAV of the swarm and has a finite window and shape.
    fn validate_disturbances(&self) -> Result<(), ScenarioError> {
        let n = self.agents;
        for (i, d) in self.disturbances.iter().enumerate() {
            if d.uav < 1 || d.uav as usize > n {
                return Err(invalid(
                    format!("disturbances[{i}].uav"),
                    format!(
                        "must name a UAV in 1..={n} (got {}){}",
                        d.uav,
                        // The one a user meets first: `--agents 1` on the paper scenario.
                        if *d == Disturbance::paper() {
                            "; the paper scenario disturbs UAV 2 — fly 2 or more, or set `disturbances = []` in a scenario file"
                        } else {
                            ""
                        }
                    ),
                ));
            }
            if !(d.start_s.is_finite() && d.end_s.is_finite() && d.start_s <= d.end_s) {
                return Err(invalid(format!("disturbances[{i}]"), "needs finite start_s ≤ end_s"));
            }
            if !d.amplitude.iter().chain(d.freq_radps.iter()).all(|x| x.is_finite()) || !d.scale.is_finite() {
                return Err(invalid(
                    format!("disturbances[{i}]"),
                    "amplitude, freq_radps and scale must be finite",
                ));
            }
        }
        Ok(())
    }
}

impl Scenario {
    /// A script's series are non-empty with strictly increasing times; an estimator's leaders
    /// are distinct UAVs of the swarm and its gain positive.
    fn validate_commands(&self) -> Result<(), ScenarioError> {
        if let CommandProfile::Script {
            v_mps,
            roll_deg,
            pitch_deg,
            yaw_deg,
        } = &self.commands
        {
            let series = [
                ("v_mps", v_mps),
                ("roll_deg", roll_deg),
                ("pitch_deg", pitch_deg),
                ("yaw_deg", yaw_deg),
            ];
            for (name, points) in series {
                let field = format!("commands.{name}");
                if points.is_empty() {
                    return Err(invalid(field, "needs at least one [t_s, value] point"));
                }
                if let Some(i) = (1..points.len()).find(|&i| points[i][0] <= points[i - 1][0]) {
                    return Err(invalid(
                        format!("{field}[{i}]"),
                        format!(
                            "times must increase strictly (t = {} after {})",
                            points[i][0],
                            points[i - 1][0]
                        ),
                    ));
                }
            }
        }
        let Some(est) = &self.command_estimator else {
            return Ok(());
        };
        positive_finite("command_estimator.gain_per_s", est.gain_per_s)?;
        let n = self.agents;
        if est.leaders.is_empty() {
            return Err(invalid("command_estimator.leaders", "needs at least one UAV id"));
        }
        for (i, &id) in est.leaders.iter().enumerate() {
            if id < 1 || id as usize > n {
                return Err(invalid(
                    format!("command_estimator.leaders[{i}]"),
                    format!("must name a UAV in 1..={n} (got {id})"),
                ));
            }
            if est.leaders[..i].contains(&id) {
                return Err(invalid(
                    format!("command_estimator.leaders[{i}]"),
                    format!("UAV {id} is listed twice"),
                ));
            }
        }
        Ok(())
    }
}

/// The two channels' performance functions, the trigger, the gains and the fuzzy basis.
fn validate_controller(c: &ControllerParams) -> Result<(), ScenarioError> {
    validate_channel("controller.velocity", &c.velocity)?;
    validate_channel("controller.attitude", &c.attitude)?;
    validate_trigger(c)?;
    validate_gains(c)?;
    let fz = &c.fuzzy;
    if !(fz.sigma_lower > 0.0 && fz.sigma_upper >= fz.sigma_lower && fz.sigma_upper.is_finite()) {
        return Err(invalid("controller.fuzzy", "needs 0 < sigma_lower ≤ sigma_upper"));
    }
    Ok(())
}

/// `controller.trigger`: the thresholds and bounds that scale a rule are positive, the
/// additive terms may be zero.
fn validate_trigger(c: &ControllerParams) -> Result<(), ScenarioError> {
    let tp = &c.trigger;
    check_fields(
        "controller.trigger",
        &[
            ("sigma1", tp.sigma1),
            ("sigma2", tp.sigma2),
            ("varpi", tp.varpi),
            ("m1_velocity", tp.m1_velocity),
            ("m1_omega", tp.m1_omega),
        ],
        positive_finite,
    )?;
    check_fields(
        "controller.trigger",
        &[
            ("sigma3", tp.sigma3),
            ("sigma4", tp.sigma4),
            ("zeta0", tp.zeta0),
            ("c_omega_d", tp.c_omega_d),
        ],
        non_negative,
    )
}

/// `controller.gains`. §7.6: the robust widths divide (2l²); the couplings, feedbacks and
/// leaks may be switched off for experiments, never reversed.
fn validate_gains(c: &ControllerParams) -> Result<(), ScenarioError> {
    let g = &c.gains;
    check_fields(
        "controller.gains",
        &[
            ("l_v1", g.l_v1),
            ("l_v2", g.l_v2),
            ("l_omega1", g.l_omega1),
            ("l_omega2", g.l_omega2),
        ],
        positive_finite,
    )?;
    check_fields(
        "controller.gains",
        &[
            ("lambda_v", g.lambda_v),
            ("k_v", g.k_v),
            ("o_v", g.o_v),
            ("lambda_omega", g.lambda_omega),
            ("k1", g.k1),
            ("k2", g.k2),
            ("o_omega", g.o_omega),
        ],
        non_negative,
    )
}

/// The airframe's dimensions and inertias are positive, its inertia matrix positive definite.
fn validate_airframe(af: &FixedWingParams) -> Result<(), ScenarioError> {
    check_fields(
        "airframe",
        &[
            ("mass_kg", af.mass_kg),
            ("span_m", af.span_m),
            ("wing_area_m2", af.wing_area_m2),
            ("chord_m", af.chord_m),
            ("rho_kgpm3", af.rho_kgpm3),
            ("j_xx", af.j_xx),
            ("j_yy", af.j_yy),
            ("j_zz", af.j_zz),
        ],
        positive_finite,
    )?;
    if af.j_xx * af.j_zz <= af.j_xz * af.j_xz {
        return Err(invalid(
            "airframe.j_xz",
            "inertia matrix must be positive definite (j_xx·j_zz > j_xz²)",
        ));
    }
    Ok(())
}

fn positive_finite(field: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("must be > 0 and finite (got {v})")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("must be ≥ 0 and finite (got {v})")))
    }
}

/// `check` on every `(name, value)` of the table `prefix`, each reported as `prefix.name`.
fn check_fields(
    prefix: &str,
    fields: &[(&str, f64)],
    check: fn(&str, f64) -> Result<(), ScenarioError>,
) -> Result<(), ScenarioError> {
    fields.iter().try_for_each(|&(f, v)| check(&format!("{prefix}.{f}"), v))
}

fn validate_channel(prefix: &str, c: &ChannelParams) -> Result<(), ScenarioError> {
    for (f, v) in [("p1", c.p1), ("p2", c.p2)] {
        if !(v > 0.0 && v < 1.0) {
            return Err(invalid(format!("{prefix}.{f}"), format!("must be in (0, 1) (got {v})")));
        }
    }
    positive_finite(&format!("{prefix}.t_f"), c.t_f)?;
    positive_finite(&format!("{prefix}.t_s"), c.t_s)?;
    positive_finite(&format!("{prefix}.eta_inf"), c.eta_inf)?;
    if !(c.eta0.is_finite() && c.eta0 > c.eta_inf) {
        return Err(invalid(
            format!("{prefix}.eta0"),
            format!("must exceed eta_inf = {} (got {})", c.eta_inf, c.eta0),
        ));
    }
    check_fields(
        prefix,
        &[
            ("q1", c.q1),
            ("q2", c.q2),
            ("c_relax", c.c_relax),
            ("c_open", c.c_open),
            ("delta", c.delta),
        ],
        non_negative,
    )?;
    positive_finite(&format!("{prefix}.s_exp"), c.s_exp)
}
