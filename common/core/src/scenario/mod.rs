//! Scenarios (model.md §10): a serde-typed description with the paper scenario embedded as the
//! default, TOML files that override any subset of it, validation, and resolution into a
//! graph and initial states.

mod fault_flag;
mod faults;
mod initial;
mod label;
mod mechanism;
mod overrides;
mod print;
mod recording;
mod resolve;
mod shape;
mod topology;
mod validate;

pub use fault_flag::{parse_fault_flag, FAULT_FLAG_GRAMMAR};
pub use faults::{Effect, Fault, FaultSpec, SensorChannel, Surface, Target};
pub use initial::InitialCondition;
pub use overrides::Override;
pub use print::{commented_toml, commented_toml_with};
pub use recording::{parse_uav_list, McapMode, RecordingParams, TrajectoryFormat};
pub use resolve::Resolved;
pub use topology::{Graph, Topology, TopologyKind};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The largest swarm a scenario may describe. In-process that is ≈ 0.6 GB and 3.4 s for the
/// first two steps of a ring; across processes the machine's memory bounds N well below it.
pub const MAX_AGENTS: usize = 100_000;

/// The largest scenario file read (bytes): the paper scenario printed in full is ≈ 7 kB, an
/// `[[initial]]` list for 10 000 UAVs ≈ 0.8 MB.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// The longest delivery delay of a broadcast, in steps (50 s at the paper's dt).
pub const MAX_DELAY_STEPS: u64 = 10_000;

use crate::control::{CommandEstimatorParams, CommandProfile, ControllerParams};
use crate::model::{Disturbance, FixedWingParams};
use crate::trigger::{Dstcm, MechanismError, MechanismName, TriggerMechanism};

/// Error of loading or validating a scenario; every message names the offending field.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    #[error("scenario file {path}: {message}")]
    Parse { path: String, message: String },
    #[error("invalid {field}: {reason}")]
    Invalid { field: String, reason: String },
    /// A `--set KEY=VALUE` (or a sweep's grid value) that cannot be applied or read.
    #[error("{arg}: {reason}")]
    Override { arg: String, reason: String },
    #[error("invalid {field}: {source}")]
    Mechanism {
        field: String,
        #[source]
        source: Box<MechanismError>,
    },
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// What the metrics look at (model.md §11).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsParams {
    /// Window for the Table-3 counts (s): triggers and monitoring over `[0, window_s)`.
    pub window_s: f64,
    /// Settling band of `T_s`, relative to the initial error (§11.1).
    pub settle_band: f64,
}

impl Default for MetricsParams {
    fn default() -> Self {
        Self {
            window_s: 25.0,
            settle_band: 0.02,
        }
    }
}

/// The plant's inputs for a UAV whose agent is dead (docs/faults.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Failsafe {
    /// Keep the last controls the agent sent (default: a smooth continuation of the manoeuvre).
    Hold,
    /// Neutral surfaces and the thrust that balances drag at the current airspeed.
    Neutral,
}

/// A complete run description. `Default` is the paper scenario of §10.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name used in run directories and reports.
    pub name: String,
    /// Number of UAVs `N ≥ 1`.
    pub agents: usize,
    /// Step `Δt` (s).
    pub dt: f64,
    /// Horizon (s).
    pub t_end: f64,
    /// Seed of everything random (random graphs, generated initial conditions).
    pub seed: u64,
    /// Communication mechanism: a name in the registry the scenario is resolved against.
    pub mechanism: MechanismName,
    /// Parameter tables of the mechanisms that have their own, `[mechanisms.<name>]`.
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub mechanisms: toml::Table,
    /// Delivery delay of a broadcast (steps; §9.1). Multi-process runs need ≥ 1.
    pub comm_delay_steps: u64,
    /// Probability that a broadcast value is lost at its sender (message-fault experiments).
    pub comm_drop_prob: f64,
    /// Neighbour-side staleness (s): a neighbour none of whose broadcasts sampled in the last
    /// `comm_stale_after_s` has been released to an agent leaves its consensus terms until the
    /// next one is (docs/faults.md). Absent: neighbour values are held forever (§9.1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub comm_stale_after_s: Option<f64>,
    /// What the plant applies to a UAV whose agent died.
    pub failsafe: Failsafe,
    pub topology: Topology,
    pub airframe: FixedWingParams,
    pub controller: ControllerParams,
    pub commands: CommandProfile,
    /// Present: only `leaders` know the commands; the others estimate them from their
    /// neighbours' broadcasts (model.md §15.1). Absent: every UAV knows them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command_estimator: Option<CommandEstimatorParams>,
    /// Per-UAV initial conditions; omitted ⇒ the paper's for N = 3, generated otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial: Option<Vec<InitialCondition>>,
    pub disturbances: Vec<Disturbance>,
    pub metrics: MetricsParams,
    /// Injected faults: links, sensors, actuators (`[[faults]]`, docs/faults.md).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
    /// What the run writes of its trajectory (`[recording]`); never what it computes.
    pub recording: RecordingParams,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "paper".into(),
            agents: 3,
            dt: 0.005,
            t_end: 30.0,
            seed: 0,
            mechanism: MechanismName::from_static(Dstcm::NAME),
            mechanisms: toml::Table::new(),
            comm_delay_steps: 1,
            comm_drop_prob: 0.0,
            comm_stale_after_s: None,
            failsafe: Failsafe::Hold,
            topology: Topology::default(),
            airframe: FixedWingParams::default(),
            controller: ControllerParams::default(),
            commands: CommandProfile::Paper,
            command_estimator: None,
            initial: None,
            disturbances: vec![Disturbance::paper()],
            metrics: MetricsParams::default(),
            faults: Vec::new(),
            recording: RecordingParams::default(),
        }
    }
}

impl Scenario {
    /// Parses a TOML override of the paper scenario; `path` only labels errors. Beyond what
    /// serde checks, every number must be finite (NaN or ±inf anywhere is refused, named by its
    /// field) and every array must have exactly the length its field takes (serde would drop
    /// the extra elements of a fixed-size array or a tuple silently).
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ScenarioError> {
        let parse_error = |e: toml::de::Error| {
            // 1 + the line breaks before the span: `lines()` would not count the line the span
            // starts, when it starts a line, and name the line before it (a table's header).
            let line = e.span().map(|s| {
                let before = text.get(..s.start.min(text.len())).unwrap_or(text);
                before.matches('\n').count() + 1
            });
            let msg = e.message().replace('\n', " ");
            ScenarioError::Parse {
                path: path.into(),
                message: match line {
                    Some(l) => match shape::field_at(text, l) {
                        Some(field) => format!("line {l} ({field}): {msg}"),
                        None => format!("line {l}: {msg}"),
                    },
                    None => msg,
                },
            }
        };
        let table = toml::from_str::<toml::Table>(text).map_err(parse_error)?;
        shape::check_finite(&table)?;
        let scenario = toml::from_str::<Scenario>(text).map_err(parse_error)?;
        let typed = toml::Table::try_from(&scenario).map_err(|e| invalid("scenario", e.to_string()))?;
        shape::check_lengths(&table, &typed)?;
        Ok(scenario)
    }

    /// Loads a scenario file: a regular file of at most [`MAX_SCENARIO_BYTES`] (a device such
    /// as `/dev/zero`, a FIFO or a directory is refused before it is opened).
    pub fn load(path: &std::path::Path) -> Result<Self, ScenarioError> {
        use std::io::Read;
        let label = path.display().to_string();
        let fail = |message: String| ScenarioError::Parse {
            path: label.clone(),
            message,
        };
        let meta = std::fs::metadata(path).map_err(|e| fail(e.to_string()))?;
        if !meta.is_file() {
            return Err(fail("not a regular file".into()));
        }
        let too_big = || {
            fail(format!(
                "larger than {} bytes (the limit of a scenario file)",
                MAX_SCENARIO_BYTES
            ))
        };
        if meta.len() > MAX_SCENARIO_BYTES {
            return Err(too_big());
        }
        let file = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
        // The file may have grown since the stat: read at most one byte past the limit.
        let mut bytes = Vec::new();
        file.take(MAX_SCENARIO_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| fail(e.to_string()))?;
        if bytes.len() as u64 > MAX_SCENARIO_BYTES {
            return Err(too_big());
        }
        let text = String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8 text ({e})")))?;
        Self::from_toml(&text, &label)
    }

    /// The scenario as TOML (every field; floats round-trip exactly).
    pub fn to_toml(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| invalid("scenario", e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_paper_and_resolves() {
        let r = Scenario::default().resolve().unwrap();
        assert_eq!(r.steps, 6000);
        assert_eq!(r.graph.lambda_max, 3.0);
        assert_eq!(r.initial_states[1].vel_body_mps.x, 42.0);
    }

    #[test]
    fn partial_override() {
        let s = Scenario::from_toml("t_end = 5.0\n[controller.velocity]\neta0 = 12.0\n", "x").unwrap();
        assert_eq!(s.t_end, 5.0);
        assert_eq!(s.controller.velocity.eta0, 12.0);
        assert_eq!(s.controller.velocity.t_f, 7.0);
        assert_eq!(s.agents, 3);
    }

    fn err_of(toml: &str) -> String {
        match Scenario::from_toml(toml, "f.toml").and_then(|s| s.resolve()) {
            Ok(_) => panic!("accepted: {toml}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn scripts_and_estimators_are_checked_by_field() {
        let script = |v: &str| {
            format!("[commands]\nkind = \"script\"\nv_mps = {v}\nroll_deg = [[0.0, 0.0]]\npitch_deg = [[0.0, 5.0]]\nyaw_deg = [[0.0, 5.0]]")
        };
        for (toml, needle) in [
            (script("[]"), "invalid commands.v_mps: needs at least one"),
            (
                script("[[0.0, 45.0], [2.0, 50.0], [2.0, 55.0]]"),
                "invalid commands.v_mps[2]: times must increase",
            ),
            (script("[[0.0, 45.0, 9.0]]"), "invalid length 3, expected 2 elements"),
            (
                "[command_estimator]\nleaders = []".into(),
                "invalid command_estimator.leaders: needs at least one",
            ),
            (
                "[command_estimator]\nleaders = [1, 4]".into(),
                "invalid command_estimator.leaders[1]: must name a UAV in 1..=3 (got 4)",
            ),
            (
                "[command_estimator]\nleaders = [2, 2]".into(),
                "command_estimator.leaders[1]: UAV 2 is listed twice",
            ),
            (
                "[command_estimator]\ngain_per_s = 0.0".into(),
                "invalid command_estimator.gain_per_s: must be > 0",
            ),
            ("[command_estimator]\nleader = [1]".into(), "unknown field `leader`"),
        ] {
            let e = err_of(&toml);
            assert!(e.contains(needle), "{toml:?} → {e:?}");
        }
        let ok = Scenario::from_toml(&script("[[0.0, 45.0], [2.0, 50.0]]"), "f.toml").and_then(|s| s.resolve());
        assert!(ok.is_ok(), "{ok:?}");
    }

    #[test]
    fn validation_names_the_field() {
        let cases = [
            ("agents = 0", "agents"),
            ("agents = 100001", "1..=100000"),
            ("[controller.gains]\nk_v = -1.0", "controller.gains.k_v"),
            ("comm_delay_steps = 99999999999", "comm_delay_steps"),
            ("t_end = 0.05\ncomm_delay_steps = 11", "the run's 10 steps"),
            ("[controller.gains]\nl_v2 = 0.0", "controller.gains.l_v2"),
            ("[controller.gains]\nk2 = inf", "controller.gains.k2"),
            ("dt = -0.005", "dt"),
            ("t_end = inf", "t_end"),
            ("t_end = 0.0", "t_end"),
            ("[controller.velocity]\np1 = 1.0", "controller.velocity.p1"),
            ("[controller.attitude]\nt_f = 0.0", "controller.attitude.t_f"),
            ("[controller.attitude]\nt_s = -1.0", "controller.attitude.t_s"),
            ("[controller.velocity]\neta0 = 0.5", "controller.velocity.eta0"),
            ("[controller.velocity]\neta_inf = 0.0", "controller.velocity.eta_inf"),
            ("no_such_key = 1", "no_such_key"),
            ("[topology]\nkind = \"edges\"\nedges = [[1, 2, 1.0]]", "connected"),
            (
                "[topology]\nkind = \"edges\"\nedges = [[1, 2, -1.0], [1, 3, 1.0]]",
                "weight",
            ),
            (
                "[topology]\nkind = \"matrix\"\nmatrix = [[0, 1, 1], [0, 0, 1], [1, 1, 0]]",
                "symmetric",
            ),
            ("dt = = 1", "line 1"),
            // The first key of a table is named on its own line, not on the header's.
            (
                "[controller.gains]\nnope = 1.0",
                "line 2 (controller.gains.nope): unknown field `nope`",
            ),
            (
                "t_end = 5.0\n[controller.trigger]\nsigma1 = true",
                "line 3 (controller.trigger.sigma1)",
            ),
            ("[[disturbances]]\nuav = \"x\"", "line 2 (disturbances.uav)"),
        ];
        for (toml, needle) in cases {
            let e = err_of(toml);
            assert!(e.contains(needle), "{toml:?} → {e:?}");
            assert!(!e.contains('\n'), "one line: {e:?}");
        }
    }

    #[test]
    fn extra_array_elements_are_refused_with_the_expected_length() {
        let cases = [
            (
                "[[disturbances]]\nuav = 2\nlayer = \"omega\"\namplitude = [0.1, 0.2, 0.3, 99.0]\nfreq_radps = [1.0, 1.0, 1.0]\nstart_s = 0.0\nend_s = 1.0\nscale = 1.0",
                "disturbances[0].amplitude: has 4 elements, expected 3",
            ),
            (
                "[[disturbances]]\nuav = 2\nlayer = \"omega\"\namplitude = [0.1, 0.2, 0.3]\nfreq_radps = [1.0, 1.0, 1.0, 1.0, 1.0]\nstart_s = 0.0\nend_s = 1.0\nscale = 1.0",
                "disturbances[0].freq_radps: has 5 elements, expected 3",
            ),
            (
                "[controller.fuzzy]\ncentres = [-1.0, 0.0, 1.0, 2.0]",
                "controller.fuzzy.centres: has 4 elements, expected 3",
            ),
            (
                "[[initial]]\nspeed_mps = 40.0\neuler_deg = [0.0, 0.0, 0.0, 7.0]\npos_ned_m = [0.0, 0.0, -100.0]",
                "initial[0].euler_deg: has 4 elements, expected 3",
            ),
            (
                "[topology]\nkind = \"edges\"\nedges = [[1, 2, 1.0, 5.0], [2, 3, 1.0]]",
                "topology.edges[0]: has 4 elements, expected 3",
            ),
        ];
        for (toml, needle) in cases {
            let e = Scenario::from_toml(toml, "f.toml").unwrap_err().to_string();
            assert!(e.contains(needle), "{toml:?} → {e:?}");
        }
        // The lengths the fields take are accepted.
        let ok = "[[disturbances]]\nuav = 2\nlayer = \"omega\"\namplitude = [0.1, 0.2, 0.3]\nfreq_radps = [1.0, 1.0, 1.0]\nstart_s = 0.0\nend_s = 1.0\nscale = 1.0";
        assert_eq!(
            Scenario::from_toml(ok, "f.toml").unwrap().disturbances[0].amplitude,
            [0.1, 0.2, 0.3]
        );
    }

    #[test]
    fn non_finite_numbers_anywhere_are_refused_by_field() {
        let cases = [
            (
                "[commands]\nkind = \"constant\"\nv_ref_mps = nan\natt_ref_deg = [0.0, 0.0, 0.0]",
                "commands.v_ref_mps",
            ),
            ("[airframe]\nj_xz = inf", "airframe.j_xz"),
            (
                "[controller.fuzzy]\ncentres = [-1.0, -inf, 1.0]",
                "controller.fuzzy.centres[1]",
            ),
            ("[mechanisms.periodic]\nx = nan", "mechanisms.periodic.x"),
        ];
        for (toml, field) in cases {
            let e = Scenario::from_toml(toml, "f.toml").unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("invalid {field}: must be finite")),
                "{toml:?} → {e:?}"
            );
        }
    }

    #[test]
    fn load_refuses_devices_directories_and_big_files() {
        let dev = Scenario::load(std::path::Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(dev.contains("/dev/zero: not a regular file"), "{dev}");
        let dir = Scenario::load(std::path::Path::new("/")).unwrap_err().to_string();
        assert!(dir.contains("not a regular file"), "{dir}");
        let big = std::env::temp_dir().join(format!("dstc-big-scenario-{}.toml", std::process::id()));
        std::fs::write(&big, "#".repeat(MAX_SCENARIO_BYTES as usize + 1)).unwrap();
        let e = Scenario::load(&big).unwrap_err().to_string();
        std::fs::remove_file(&big).unwrap();
        assert!(e.contains("larger than 1048576 bytes"), "{e}");
    }

    #[test]
    fn initial_list_must_match_agents() {
        let e = err_of(
            "agents = 2\n[[initial]]\nspeed_mps = 40.0\neuler_deg = [0.0, 0.0, 0.0]\npos_ned_m = [0.0, 0.0, -100.0]\n",
        );
        assert!(e.contains("initial"), "{e}");
    }
}
