//! The distributed controller of one UAV (model.md §6–§7) and the **agent step** of §13, split in
//! its two causal phases: [`AgentController::sense`] (transforms, virtual rate, triggers —
//! steps 2–3) and [`AgentController::act`] (thrust and surfaces from the held neighbour values,
//! adaptive laws — step 4). Both read the neighbour values held at their phase.

mod commands;
mod estimator;
mod inbox;
mod params;

pub use commands::{CommandProfile, Commands};
pub use estimator::{CommandEstimator, CommandEstimatorParams};
pub use inbox::{Broadcast, Inbox, NeighbourValues};
pub use params::{ConsensusOwn, ControllerParams, Gains, SingularTerm};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::fuzzy::It2System;
use crate::model::{Aerodynamics, Controls, FixedWingParams, RollPitchTrig, UavState};
use crate::perf::{ChannelOutput, ErrorTransform};
use crate::trigger::{Context, Mechanism, Trigger, TriggerOutcome};
use crate::{D2R, R2D};

/// What one agent step reports besides its controls: the quantities of `trajectory.csv` and
/// the metrics (§11), fixed-size so it can travel in a control message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Airspeed `V` (m/s).
    pub airspeed_mps: f64,
    /// Commands `V_r` (m/s) and `φ_r` (deg).
    pub v_ref_mps: f64,
    pub att_ref_deg: [f64; 3],
    /// Per channel (velocity, roll, pitch, yaw): raw error `e`, shifted `E`, boundaries `L`, `U`,
    /// transformed `υ` (m/s or deg; υ dimensionless).
    pub e: [f64; 4],
    pub big_e: [f64; 4],
    pub lower: [f64; 4],
    pub upper: [f64; 4],
    pub upsilon: [f64; 4],
    /// Rate errors `e_ω` and virtual rates `ω_d` (deg/s).
    pub e_omega_dps: [f64; 3],
    pub omega_d_dps: [f64; 3],
    /// Adaptive estimates `Φ̂_V`, `Φ̂_ω`.
    pub phi_hat_v: f64,
    pub phi_hat_omega: f64,
    /// Bit c: channel c was monitored / fired at this step.
    pub monitored_mask: u8,
    pub fired_mask: u8,
}

/// A constraint violation found at a step (§5.4): `Π ∉ (0,1)` or a non-finite quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Violation {
    /// Channel index into [`crate::CHANNELS`].
    pub channel: u8,
}

/// Results of the sense phase kept for the act phase of the same step.
#[derive(Clone, Copy, Debug, Default)]
struct Sensed {
    ch: [ChannelOutput; 4],
    aero_force: Vector3<f64>,
    /// The sensed state with the sin/cos of its roll and pitch (for `R₂`, `R₂⁻¹` and
    /// gravity); `None` once `act` has used it.
    state: Option<(UavState, RollPitchTrig)>,
    e_omega: Vector3<f64>,
    omega_d_dot: Vector3<f64>,
    sigma_v: f64,
    s_omega: [f64; 3],
    cmd: Commands,
    /// The command given (with an estimator, `cmd` is the estimate).
    truth: Commands,
    outcomes: [TriggerOutcome; 4],
    qbar_ok: bool,
    moment: Vector3<f64>,
    control_matrix: nalgebra::Matrix3<f64>,
    omega_d: Vector3<f64>,
}

/// The controller of one UAV with all its internal state (transforms, adaptive estimates,
/// triggers, last virtual rate). Plain data; cloning it forks the controller.
#[derive(Clone, Debug)]
pub struct AgentController {
    id: u32,
    params: ControllerParams,
    /// `params.fuzzy` ready to evaluate (its constants computed once).
    fuzzy: It2System,
    airframe: FixedWingParams,
    inertia: nalgebra::Matrix3<f64>,
    dt: f64,
    lambda_max: f64,
    transforms: Option<[ErrorTransform; 4]>,
    triggers: [Trigger; 4],
    mechanism: &'static str,
    /// False when the mechanism never communicates: the consensus terms are zero.
    consensus: bool,
    phi_hat_v: f64,
    phi_hat_omega: f64,
    omega_d_prev: Option<Vector3<f64>>,
    sensed: Sensed,
    origin_t: f64,
    /// The command estimate when only leaders know the command (§15.1), with one trigger per
    /// channel's estimate.
    estimator: Option<(CommandEstimator, [Trigger; 4])>,
}

/// What the four triggers of one step see: this step's sensed values, and what their
/// derivative bounds `M_k` are made of (§9.6).
struct Sensing<'a> {
    k: u64,
    t: f64,
    dt: f64,
    ch: &'a [ChannelOutput; 4],
    e_omega: Vector3<f64>,
    omega_d: Vector3<f64>,
    sigma_v: f64,
    s_omega: [f64; 3],
    nb: &'a NeighbourValues,
    params: &'a ControllerParams,
    lambda_max: f64,
    phi_hat_v: f64,
    phi_hat_omega: f64,
}

impl<'a> Sensing<'a> {
    /// The context of channel `c`'s trigger for the signal value `value`.
    #[inline]
    fn context<'b>(&'b self, c: usize, value: f64, bound: &'b dyn Fn() -> f64) -> Context<'b> {
        let mut cx = Context::new(self.k, self.t, self.dt, c, value, bound);
        cx.transform = &self.ch[c];
        cx.neighbours = Some(self.nb.channel(c));
        cx
    }

    /// Communication (§9): one trigger per signal; `M_k` from the current `Φ̂` (§13 step 3).
    fn communicate(&self, triggers: &mut [Trigger; 4]) -> [TriggerOutcome; 4] {
        let (g, tp, lm) = (&self.params.gains, &self.params.trigger, self.lambda_max);
        let mut outcomes = [TriggerOutcome::default(); 4];
        let (f_v, phi_v, ups_v, sigma_v) = (self.ch[0].gain_f, self.phi_hat_v, self.ch[0].upsilon, self.sigma_v);
        let bound_v = || {
            tp.m1_velocity
                + (lm * g.lambda_v
                    + g.k_v
                    + f_v * f_v / (2.0 * g.l_v2 * g.l_v2)
                    + f_v * f_v * phi_v * sigma_v / (2.0 * g.l_v1 * g.l_v1))
                    * ups_v.abs()
        };
        outcomes[0] = triggers[0].evaluate(self.context(0, ups_v, &bound_v));
        for l in 0..3 {
            let (e, f_l, ups_l, wd, s_l, phi_w) = (
                self.e_omega[l],
                self.ch[l + 1].gain_f,
                self.ch[l + 1].upsilon,
                self.omega_d[l],
                self.s_omega[l],
                self.phi_hat_omega,
            );
            let bound = || {
                tp.m1_omega
                    + (g.k2
                        + lm * g.lambda_omega
                        + 1.0 / (2.0 * g.l_omega2 * g.l_omega2)
                        + phi_w * s_l / (2.0 * g.l_omega1 * g.l_omega1))
                        * e.abs()
                    + f_l * ups_l.abs()
                    + tp.c_omega_d * wd.abs()
            };
            outcomes[l + 1] = triggers[l + 1].evaluate(self.context(l + 1, e, &bound));
        }
        outcomes
    }
}

impl AgentController {
    /// A controller for UAV `id` (1-based) whose transforms start at the first `sense` call,
    /// one trigger per signal made by `mechanism`. `lambda_max` is `λ_max(𝓛)` of the
    /// communication graph (§9.6).
    pub fn new(
        id: u32,
        params: ControllerParams,
        airframe: FixedWingParams,
        mechanism: &Mechanism,
        dt: f64,
        lambda_max: f64,
    ) -> Self {
        Self {
            id,
            params,
            fuzzy: params.fuzzy.system(),
            airframe,
            inertia: airframe.inertia(),
            dt,
            lambda_max,
            transforms: None,
            triggers: std::array::from_fn(|c| mechanism.trigger(c, dt)),
            mechanism: mechanism.name(),
            consensus: mechanism.meta().consensus,
            phi_hat_v: 0.0,
            phi_hat_omega: 0.0,
            omega_d_prev: None,
            sensed: Sensed::default(),
            origin_t: 0.0,
            estimator: None,
        }
    }

    /// This controller tracks its command estimate (§15.1) instead of the command it is given;
    /// each channel's estimate is triggered by `mechanism` (the controller's own).
    pub fn with_estimator(mut self, estimator: CommandEstimator, mechanism: &Mechanism) -> Self {
        let triggers = std::array::from_fn(|c| mechanism.trigger(c, self.dt));
        self.estimator = Some((estimator, triggers));
        self
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    /// The registry name of the mechanism.
    pub fn mechanism(&self) -> &'static str {
        self.mechanism
    }

    /// Steps 2–3 of §13 at step `k`, time `t`: air data, the four channel transforms (advancing
    /// their boundaries), the virtual rate `ω_d`, the rate error, and the triggers, whose
    /// contexts carry the neighbour values held in `nb` now ([`Context::neighbours`]). Returns
    /// the broadcast of this step (possibly empty) or the violated channel.
    pub fn sense(
        &mut self,
        k: u64,
        t: f64,
        s: &UavState,
        cmd: &Commands,
        nb: &NeighbourValues,
    ) -> Result<Broadcast, Violation> {
        let truth = cmd;
        let estimated;
        let cmd = match self.estimator.as_mut() {
            None => truth,
            Some((est, _)) => {
                estimated = est.step(truth, nb);
                &estimated
            }
        };
        let dt = self.dt;
        let aero = Aerodynamics::of(&self.airframe, s);
        let v_air = aero.air.airspeed_mps;
        self.transform(t, s, cmd, v_air)?;
        // The channel outputs are written where act reads them (no copy of the four).
        let ch = &self.sensed.ch;
        let k1 = self.params.gains.k1;

        // Virtual rate (P71): φ̇* = φ̇_r + hṠ + F⁻¹(−K₁υ − ς), ω_d = R₂(φ) φ̇* (deg/s).
        let mut att_dot_star = Vector3::zeros();
        for l in 0..3 {
            let o = &ch[l + 1];
            att_dot_star[l] = cmd.att_ref_rate_dps[l] + o.h_s_dot + (-k1 * o.upsilon - o.varsigma) / o.gain_f;
        }
        let trig = RollPitchTrig::of(&s.euler_rad);
        let omega_d = trig.r2_euler_to_rates() * att_dot_star;
        let e_omega = s.rates_body_radps * R2D - omega_d;
        let omega_d_dot = match self.omega_d_prev {
            Some(prev) => (omega_d - prev) / dt,
            None => Vector3::zeros(),
        };
        self.omega_d_prev = Some(omega_d);
        let (sigma_v, s_omega) = bases(&self.fuzzy, s, v_air, ch, &e_omega);

        let mut outcomes = Sensing {
            k,
            t,
            dt,
            ch,
            e_omega,
            omega_d,
            sigma_v,
            s_omega,
            nb,
            params: &self.params,
            lambda_max: self.lambda_max,
            phi_hat_v: self.phi_hat_v,
            phi_hat_omega: self.phi_hat_omega,
        }
        .communicate(&mut self.triggers);
        if let Some((est, triggers)) = self.estimator.as_mut() {
            let tp = &self.params.trigger;
            let (values, rates, start) = (cmd.values(), cmd.rates(), est.start());
            for (c, o) in outcomes.iter_mut().enumerate() {
                let (x, rate) = (values[c] - start[c], rates[c].abs());
                let m1 = if c == 0 { tp.m1_velocity } else { tp.m1_omega };
                let bound = || m1 + rate;
                let e = triggers[c].evaluate(Context::new(k, t, dt, c, x, &bound));
                o.fired |= e.fired;
                o.monitored |= e.monitored;
            }
        }
        let mut b = Broadcast {
            uav: self.id,
            step: k,
            mask: 0,
            values: [0.0; 4],
            command: self.estimator.is_some().then(|| cmd.values()),
        };
        let values = [ch[0].upsilon, e_omega[0], e_omega[1], e_omega[2]];
        for c in 0..4 {
            if outcomes[c].fired {
                b.mask |= 1 << c;
                b.values[c] = values[c];
            }
        }
        let se = &mut self.sensed;
        se.aero_force = aero.force_body_n;
        se.state = Some((*s, trig));
        se.e_omega = e_omega;
        se.omega_d_dot = omega_d_dot;
        se.sigma_v = sigma_v;
        se.s_omega = s_omega;
        se.cmd = *cmd;
        se.outcomes = outcomes;
        se.qbar_ok = aero.air.qbar_pa > 0.0;
        se.moment = aero.moment_body_nm;
        se.control_matrix = aero.control_effectiveness;
        se.omega_d = omega_d;
        se.truth = *truth;
        Ok(b)
    }

    /// The four channel transforms at time `t` (started at the first call), advanced by one
    /// step into `sensed.ch`, or the first channel whose constraint broke (then `sensed` holds
    /// nothing for act).
    fn transform(&mut self, t: f64, s: &UavState, cmd: &Commands, v_air: f64) -> Result<(), Violation> {
        let p = &self.params;
        let att_deg = s.euler_rad * R2D;
        let e_raw = [
            v_air - cmd.v_ref_mps,
            att_deg.x - cmd.att_ref_deg[0],
            att_deg.y - cmd.att_ref_deg[1],
            att_deg.z - cmd.att_ref_deg[2],
        ];
        if self.transforms.is_none() {
            self.origin_t = t;
            self.transforms = Some([
                ErrorTransform::new(p.velocity, e_raw[0], t),
                ErrorTransform::new(p.attitude, e_raw[1], t),
                ErrorTransform::new(p.attitude, e_raw[2], t),
                ErrorTransform::new(p.attitude, e_raw[3], t),
            ]);
        }
        let Some(tr) = self.transforms.as_mut() else {
            unreachable!("initialised above")
        };
        let ch = &mut self.sensed.ch;
        for c in 0..4 {
            ch[c] = tr[c].step(e_raw[c], t, self.dt);
        }
        match (0..4).find(|&c| !ch[c].holds()) {
            Some(c) => {
                self.sensed.state = None;
                Err(Violation { channel: c as u8 })
            }
            None => Ok(()),
        }
    }

    /// Step 4 of §13: thrust (P38) and surfaces (P70) from this step's sensed values and the
    /// neighbour values held in `nb` (what arrived by the end of the previous step), then the
    /// Euler step of both adaptive laws (P39, P72). Call once after each successful `sense`.
    pub fn act(&mut self, nb: &NeighbourValues) -> (Controls, Telemetry) {
        let p = &self.params;
        let g = &p.gains;
        let dt = self.dt;
        let se = &self.sensed;
        let Some((s, trig)) = se.state else {
            return (Controls::default(), Telemetry::default());
        };
        let ch = &se.ch;
        let af = &self.airframe;
        let v_air = s.airspeed_mps();
        let comm = self.consensus;

        // Consensus terms with the own current (or sampled) value and neighbours' held values.
        let own = match p.consensus_own {
            ConsensusOwn::Current => [ch[0].upsilon, se.e_omega[0], se.e_omega[1], se.e_omega[2]],
            ConsensusOwn::Sampled => [0, 1, 2, 3].map(|c| self.triggers[c].held()),
        };
        let cons = if comm { nb.consensus(&own) } else { [0.0; 4] };

        // Velocity layer (P38, P39).
        let v = &s.vel_body_mps;
        let g_body = trig.gravity_body(af.gravity_mps2);
        let vel = &ch[0];
        let (f_v, ups_v) = (vel.gain_f, vel.upsilon);
        let omega_v = v.dot(&(g_body + se.aero_force / af.mass_kg)) / v_air - se.cmd.v_ref_rate_mps2 - vel.h_s_dot;
        let chi = v.x / (af.mass_kg * v_air);
        let mut bracket = (-g.lambda_v * cons[0] - g.k_v * ups_v - vel.varsigma) / f_v
            - omega_v
            - f_v * self.phi_hat_v * se.sigma_v * ups_v / (2.0 * g.l_v1 * g.l_v1)
            - f_v * ups_v / (2.0 * g.l_v2 * g.l_v2);
        if p.singular == SingularTerm::Reg {
            let (c_s, eps) = (0.5, 0.2);
            bracket -= c_s * ups_v / ((ups_v * ups_v + eps * eps) * f_v);
        }
        let thrust = bracket / chi;
        let phi_v_dot = f_v * f_v * ups_v * ups_v * se.sigma_v / (2.0 * g.l_v1 * g.l_v1) - g.o_v * self.phi_hat_v;

        // Attitude layer (P70, P72), deg/s².
        let e_w = se.e_omega;
        let upsilon_w = Vector3::new(e_w[0] * se.s_omega[0], e_w[1] * se.s_omega[1], e_w[2] * se.s_omega[2]);
        let f_ups = Vector3::new(
            ch[1].gain_f * ch[1].upsilon,
            ch[2].gain_f * ch[2].upsilon,
            ch[3].gain_f * ch[3].upsilon,
        );
        let eta_phi = upsilon_w * (self.phi_hat_omega / (2.0 * g.l_omega1 * g.l_omega1))
            + e_w / (2.0 * g.l_omega2 * g.l_omega2)
            + trig.r2_inv_rates_to_euler().transpose() * f_ups;
        let c_w = Vector3::new(cons[1], cons[2], cons[3]);
        let w_dot_cmd = -e_w * g.k2 - eta_phi - c_w * g.lambda_omega + se.omega_d_dot;
        let w = &s.rates_body_radps;
        let jw = self.inertia * w;
        let rhs = self.inertia * (w_dot_cmd * D2R) + w.cross(&jw) - se.moment;
        let surfaces = if se.qbar_ok {
            se.control_matrix
                .lu()
                .solve(&rhs)
                .unwrap_or_else(|| Vector3::repeat(f64::NAN))
        } else {
            Vector3::repeat(f64::NAN)
        };
        let phi_w_dot = e_w.dot(&upsilon_w) / (2.0 * g.l_omega1 * g.l_omega1) - g.o_omega * self.phi_hat_omega;

        let telemetry = self.telemetry(v_air, &e_w);
        self.phi_hat_v += dt * phi_v_dot;
        self.phi_hat_omega += dt * phi_w_dot;
        self.sensed.state = None;
        (
            Controls {
                thrust_n: thrust,
                surfaces_rad: surfaces,
            },
            telemetry,
        )
    }

    /// What this step's act reports: the sensed channel outputs, the rate errors, the adaptive
    /// estimates before this step's update and the trigger outcomes. With a command estimator
    /// the commands and raw errors `e` are against the true command (what tracking is judged
    /// by); `E`, `L`, `U`, `υ` stay the controller's, against its estimate.
    #[inline]
    fn telemetry(&self, v_air: f64, e_w: &Vector3<f64>) -> Telemetry {
        let se = &self.sensed;
        let ch = &se.ch;
        // With an estimator `e` is the controller's error (against `cmd`, the estimate)
        // moved by the estimate's offset from the true command.
        let e = match self.estimator {
            None => ch.map(|o| o.e),
            Some(_) => {
                let (used, truth) = (se.cmd.values(), se.truth.values());
                [0, 1, 2, 3].map(|c| ch[c].e + (used[c] - truth[c]))
            }
        };
        Telemetry {
            airspeed_mps: v_air,
            v_ref_mps: se.truth.v_ref_mps,
            att_ref_deg: se.truth.att_ref_deg,
            e,
            big_e: ch.map(|o| o.big_e),
            lower: ch.map(|o| o.lower),
            upper: ch.map(|o| o.upper),
            upsilon: ch.map(|o| o.upsilon),
            e_omega_dps: [e_w[0], e_w[1], e_w[2]],
            omega_d_dps: [se.omega_d[0], se.omega_d[1], se.omega_d[2]],
            phi_hat_v: self.phi_hat_v,
            phi_hat_omega: self.phi_hat_omega,
            monitored_mask: mask(se.outcomes.map(|o| o.monitored)),
            fired_mask: mask(se.outcomes.map(|o| o.fired)),
        }
    }
}

/// Fuzzy bases (§8): `Σ_V` over the three body axes, and `S_ωlᵀS_ωl` per rate channel.
fn bases(fz: &It2System, s: &UavState, v_air: f64, ch: &[ChannelOutput; 4], e_omega: &Vector3<f64>) -> (f64, [f64; 3]) {
    let v = &s.vel_body_mps;
    let ups_v = ch[0].upsilon;
    let sigma_v = if v_air > 0.0 {
        // The first input is the same on the three axes: its memberships once.
        let m_ups = fz.memberships(ups_v / 2.0);
        (0..3)
            .map(|a| v[a] * v[a] * fz.norm_sq_with(&m_ups, v[a] / v_air))
            .sum::<f64>()
            / (v_air * v_air)
    } else {
        0.0
    };
    let mut s_omega = [0.0; 3];
    for l in 0..3 {
        s_omega[l] = fz.norm_sq(ch[l + 1].upsilon, e_omega[l] / 5.0);
    }
    (sigma_v, s_omega)
}

fn mask(bits: [bool; 4]) -> u8 {
    bits.iter().enumerate().fold(0, |m, (i, &b)| m | ((b as u8) << i))
}
