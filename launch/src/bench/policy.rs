//! Placement and waiting policies, spelled once for both programs measured: `swarm run`
//! (`--placement`, `--wait`) and `swarm-floor` (`--pin`, `--wait`, `--spin-us`).

use serde::Serialize;

use crate::cli::{PlacementArg, WaitArg};

use crate::run::SPIN_US;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    None,
    OneCore,
    Spread,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Wait {
    Block,
    Spin,
}

/// One concrete policy (no `auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Policy {
    pub placement: Placement,
    pub wait: Wait,
}

impl Policy {
    /// Every placement × wait combination, for `--policy-sweep`.
    pub const ALL: [Policy; 6] = [
        Policy::new(Placement::None, Wait::Block),
        Policy::new(Placement::None, Wait::Spin),
        Policy::new(Placement::OneCore, Wait::Block),
        Policy::new(Placement::OneCore, Wait::Spin),
        Policy::new(Placement::Spread, Wait::Block),
        Policy::new(Placement::Spread, Wait::Spin),
    ];

    pub const fn new(placement: Placement, wait: Wait) -> Self {
        Self { placement, wait }
    }

    /// The flags' policy, `auto` resolved by `swarm run`'s own rule.
    pub fn from_flags(p: PlacementArg, w: WaitArg, cpus: usize) -> Self {
        let (placement, spin_us) = crate::run::resolve_policy(p, w, cpus);
        Self {
            placement: match placement {
                common::node::Placement::None => Placement::None,
                common::node::Placement::OneCore => Placement::OneCore,
                common::node::Placement::Spread => Placement::Spread,
            },
            wait: if spin_us > 0 { Wait::Spin } else { Wait::Block },
        }
    }

    pub fn placement_name(self) -> &'static str {
        match self.placement {
            Placement::None => "none",
            Placement::OneCore => "one-core",
            Placement::Spread => "spread",
        }
    }

    pub fn wait_name(self) -> &'static str {
        match self.wait {
            Wait::Block => "block",
            Wait::Spin => "spin",
        }
    }

    /// `spread+spin`.
    pub fn label(self) -> String {
        format!("{}+{}", self.placement_name(), self.wait_name())
    }

    /// `swarm run` flags.
    pub fn run_args(self) -> [String; 4] {
        [
            "--placement".into(),
            self.placement_name().into(),
            "--wait".into(),
            self.wait_name().into(),
        ]
    }

    /// `swarm-floor` flags for the same policy.
    pub fn floor_args(self) -> Vec<String> {
        let wait = match self.wait {
            Wait::Block => "block",
            Wait::Spin => "spin-then-block",
        };
        vec![
            "--pin".into(),
            self.placement_name().into(),
            "--wait".into(),
            wait.into(),
            "--spin-us".into(),
            SPIN_US.to_string(),
        ]
    }
}
