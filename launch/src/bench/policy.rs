//! Placement and waiting policies, spelled once for both runs measured: `swarm run` and the
//! IPC floor take the same `--placement`, `--wait` and `--spin-us`.

use serde::Serialize;

use crate::cli::{PlacementArg, WaitArg};
use dstc_node::Placement;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Wait {
    Block,
    /// Poll with `sched_yield` for this many µs, then block.
    Spin(u64),
}

/// One concrete policy (no `auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Policy {
    pub placement: Placement,
    pub wait: Wait,
}

impl Policy {
    /// Every placement × {block, spin `spin_us`}, for `--policy-sweep`.
    pub fn all(spin_us: u64) -> [Policy; 6] {
        let spin = Wait::Spin(spin_us);
        [
            Policy::new(Placement::None, Wait::Block),
            Policy::new(Placement::None, spin),
            Policy::new(Placement::OneCore, Wait::Block),
            Policy::new(Placement::OneCore, spin),
            Policy::new(Placement::Spread, Wait::Block),
            Policy::new(Placement::Spread, spin),
        ]
    }

    pub const fn new(placement: Placement, wait: Wait) -> Self {
        Self { placement, wait }
    }

    /// The flags' policy for `n` UAVs on `cpus` CPUs, `auto` resolved by `swarm run`'s own rule.
    pub fn from_flags(
        p: PlacementArg,
        w: WaitArg,
        spin_us: Option<u64>,
        n: usize,
        cpus: usize,
    ) -> Result<Self, String> {
        let (placement, spin_us) = crate::run::resolve_policy(p, w, spin_us, n, cpus)?;
        Ok(Self {
            placement,
            wait: if spin_us > 0 { Wait::Spin(spin_us) } else { Wait::Block },
        })
    }

    /// The same placement, waiting `wait`.
    pub fn with_wait(self, wait: Wait) -> Self {
        Self { wait, ..self }
    }

    pub fn placement_name(self) -> &'static str {
        self.placement.name()
    }

    pub fn wait_name(self) -> &'static str {
        match self.wait {
            Wait::Block => "block",
            Wait::Spin(_) => "spin",
        }
    }

    /// The poll budget (µs; 0 = block at once).
    pub fn spin_us(self) -> u64 {
        match self.wait {
            Wait::Block => 0,
            Wait::Spin(us) => us,
        }
    }

    /// `spread+spin30us`, `one-core+block`.
    pub fn label(self) -> String {
        match self.wait {
            Wait::Block => format!("{}+block", self.placement_name()),
            Wait::Spin(us) => format!("{}+spin{us}us", self.placement_name()),
        }
    }

    /// `swarm run` flags (and the floor's: the same).
    pub fn run_args(self) -> Vec<String> {
        let mut v = vec![
            "--placement".into(),
            self.placement_name().into(),
            "--wait".into(),
            self.wait_name().into(),
        ];
        if let Wait::Spin(us) = self.wait {
            v.extend(["--spin-us".into(), us.to_string()]);
        }
        v
    }
}
