//! The communication mechanisms of model.md §9 (P25–P30, P52) as plug-ins.
//!
//! A mechanism is a type implementing [`TriggerMechanism`]: its name and metadata, its parameter
//! table (a serde struct of its own), a constructor for one triggered signal, and the rule that
//! decides at each step whether that signal is broadcast, seeing everything in a [`Context`].
//! One instance runs per triggered signal (`υ_V`, `e_ωp`, `e_ωq`, `e_ωr` of each UAV), so
//! per-channel state lives in the instance.
//!
//! Mechanisms are found by name in a [`Registry`]; [`Registry::builtin`] holds the paper's
//! (`dstcm`, `detcm`, `setcm`, `periodic`, `none`) and is what the binaries use. A scenario is
//! resolved against a registry into a [`Mechanism`], which makes the per-signal [`Trigger`]s.
//! The walk-through is docs/mechanisms.md.

mod context;
mod instance;
mod paper;
mod registry;

pub use context::{Context, Neighbours};
pub use instance::{Mechanism, Trigger};
pub use paper::{Detcm, Dstcm, Periodic, Setcm, Silent, TriggerParams};
pub use registry::{Entry, MechanismError, MechanismName, ParamSource, Registry, RegistryError};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fmt;

/// What one evaluation of a trigger did at a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TriggerOutcome {
    /// The rule was evaluated at this step ("monitoring", §11.2).
    pub monitored: bool,
    /// The signal was sampled and broadcast.
    pub fired: bool,
}

impl TriggerOutcome {
    /// Monitored, and fired if `fired`.
    pub const fn monitored(fired: bool) -> Self {
        Self { monitored: true, fired }
    }
}

/// Where a mechanism's parameters are read from in a scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamTable {
    /// Its own table `[mechanisms.<name>]` (absent ⇒ the parameter struct's defaults).
    Own,
    /// The shared `[controller.trigger]` table of the paper's event and self-triggered rules.
    Shared,
}

/// The parameter a mechanism lets `swarm compare` tune to match DSTCM's accuracy (as σ₁ for
/// DETCM and SETCM): a key of its parameter table whose value is a positive float.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Weight {
    /// The key in the mechanism's parameter table.
    pub key: &'static str,
    /// How reports write it (e.g. `σ₁`).
    pub symbol: &'static str,
    /// The way the rule sends more messages (and so gets more accurate): the search goes from
    /// the scenario's value that way.
    pub more_messages: Toward,
}

/// A direction along a weight's axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Toward {
    Larger,
    Smaller,
}

/// What reports, figures and the scenario printer show of a mechanism.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Meta {
    /// Display name (e.g. `DSTCM`).
    pub display: &'static str,
    /// One line: what the rule does (and its model.md section).
    pub summary: &'static str,
    /// Figure colour, RGB.
    pub colour: [u8; 3],
    /// The tunable weight, if the rule declares one.
    pub weight: Option<Weight>,
    /// False for a mechanism that never communicates: the consensus terms are then zero
    /// instead of using neighbour values that never arrive.
    pub consensus: bool,
    /// One line per key of the parameter table (unit and meaning), for `swarm scenario print`.
    pub params: &'static [(&'static str, &'static str)],
}

/// A parameter struct that has no keys (an empty table, or none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

/// A parameter that a mechanism's [`TriggerMechanism::check`] rejects.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InvalidParam {
    /// The key in the mechanism's parameter table.
    pub key: String,
    pub reason: String,
}

impl InvalidParam {
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// A communication mechanism for one scalar signal `x` (model.md §9): one instance per
/// triggered signal, made by [`TriggerMechanism::new`] from the parameter table.
///
/// The driver keeps the held value `x̂` (the last broadcast, [`Context::held`]): when
/// [`TriggerMechanism::evaluate`] reports a fire, `x̂` becomes `x` and `x` is broadcast.
pub trait TriggerMechanism: Clone + fmt::Debug + Send + Sync + 'static {
    /// The registry name: what `mechanism = "…"` and `--mechanism` take. Lowercase ASCII
    /// letters, digits, `-` and `_`.
    const NAME: &'static str;
    const META: Meta;
    /// Where the parameters are read from; a new mechanism has its own table.
    const TABLE: ParamTable = ParamTable::Own;
    /// The parameter table. Use `#[serde(deny_unknown_fields, default)]` so a misspelt key is
    /// an error and every key may be omitted.
    type Params: Serialize + DeserializeOwned + Default + Clone + fmt::Debug + Send + Sync + 'static;

    /// Checks parameters beyond their types (signs, ranges); run when a scenario resolves.
    fn check(_params: &Self::Params) -> Result<(), InvalidParam> {
        Ok(())
    }

    /// The instance for channel `channel` (index into [`crate::CHANNELS`]) at step `dt`.
    fn new(params: &Self::Params, channel: usize, dt: f64) -> Self;

    /// Decides at one step whether the signal is broadcast.
    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome;

    /// The per-signal trigger running this instance. The built-ins override it with a
    /// statically dispatched variant; other mechanisms keep the boxed default.
    #[doc(hidden)]
    fn into_trigger(self) -> Trigger {
        Trigger::boxed(Box::new(self))
    }
}
