//! One triggered signal's trigger (a mechanism instance and the signal's held value), and a
//! scenario's resolved mechanism, which makes them.

use std::fmt;
use std::sync::Arc;

use super::paper::{Detcm, Dstcm, Periodic, Setcm, Silent};
use super::{Context, Meta, TriggerMechanism, TriggerOutcome};

/// The object-safe face of a [`TriggerMechanism`], for mechanisms outside the built-ins.
pub(crate) trait DynMechanism: fmt::Debug + Send + Sync {
    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome;
    fn clone_box(&self) -> Box<dyn DynMechanism>;
}

impl<M: TriggerMechanism> DynMechanism for M {
    #[inline]
    fn evaluate(&mut self, cx: &Context<'_>) -> TriggerOutcome {
        TriggerMechanism::evaluate(self, cx)
    }
    fn clone_box(&self) -> Box<dyn DynMechanism> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn DynMechanism> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// The built-ins by value, dispatched by a `match`; any other mechanism boxed.
#[derive(Clone, Debug)]
pub(crate) enum Rule {
    Dstcm(Dstcm),
    Detcm(Detcm),
    Setcm(Setcm),
    Periodic(Periodic),
    Silent(Silent),
    Boxed(Box<dyn DynMechanism>),
}

/// One signal's trigger: the mechanism instance and the signal's held value `x̂`.
#[derive(Clone, Debug)]
pub struct Trigger {
    rule: Rule,
    held: f64,
}

impl Trigger {
    /// The trigger running `rule`, nothing broadcast yet.
    pub(crate) fn of(rule: Rule) -> Self {
        Self { rule, held: 0.0 }
    }

    pub(crate) fn boxed(m: Box<dyn DynMechanism>) -> Self {
        Self::of(Rule::Boxed(m))
    }

    /// Evaluates the mechanism on `cx` with this signal's held value in `cx.held`; on a fire
    /// the held value becomes `cx.x`.
    #[inline(always)]
    pub fn evaluate(&mut self, mut cx: Context<'_>) -> TriggerOutcome {
        cx.held = self.held;
        let o = match &mut self.rule {
            Rule::Dstcm(m) => TriggerMechanism::evaluate(m, &cx),
            Rule::Detcm(m) => TriggerMechanism::evaluate(m, &cx),
            Rule::Setcm(m) => TriggerMechanism::evaluate(m, &cx),
            Rule::Periodic(m) => TriggerMechanism::evaluate(m, &cx),
            Rule::Silent(m) => TriggerMechanism::evaluate(m, &cx),
            Rule::Boxed(m) => evaluate_boxed(m.as_mut(), cx),
        };
        if o.fired {
            self.held = cx.x;
        }
        o
    }

    /// The value last broadcast, `x̂` (0 before the first broadcast).
    pub fn held(&self) -> f64 {
        self.held
    }
}

/// The boxed arm of [`Trigger::evaluate`], out of line: the context is then materialised in
/// memory only on this path, and the built-ins' arms read its fields from registers.
#[inline(never)]
fn evaluate_boxed(m: &mut dyn DynMechanism, cx: Context<'_>) -> TriggerOutcome {
    m.evaluate(&cx)
}

/// A scenario's mechanism with its parameters, resolved against a registry: it makes one
/// [`Trigger`] per signal. Cheap to clone.
#[derive(Clone)]
pub struct Mechanism {
    name: &'static str,
    meta: Meta,
    make: Arc<dyn Fn(usize, f64) -> Trigger + Send + Sync>,
}

impl Mechanism {
    /// The mechanism `M` with parameters `params`.
    pub fn of<M: TriggerMechanism>(params: M::Params) -> Self {
        Self {
            name: M::NAME,
            meta: M::META,
            make: Arc::new(move |channel, dt| M::new(&params, channel, dt).into_trigger()),
        }
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    pub fn meta(&self) -> &Meta {
        &self.meta
    }

    /// The trigger of channel `channel` (index into [`crate::CHANNELS`]) at step `dt`.
    pub fn trigger(&self, channel: usize, dt: f64) -> Trigger {
        (self.make)(channel, dt)
    }
}

impl fmt::Debug for Mechanism {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Mechanism")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}
