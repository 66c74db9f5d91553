//! A scenario's mechanism, resolved against a registry, and the tunable weight `swarm compare`
//! sets.

use super::{invalid, Scenario, ScenarioError};
use crate::trigger::{Entry, Mechanism, MechanismError, ParamSource, ParamTable, Registry};

fn error(context: &str, source: MechanismError) -> ScenarioError {
    ScenarioError::Mechanism {
        field: source.field().unwrap_or_else(|| context.to_string()),
        source: Box::new(source),
    }
}

impl Scenario {
    /// The tables `name`'s parameters may come from.
    pub fn param_source(&self, name: &str) -> ParamSource<'_> {
        ParamSource {
            trigger: &self.controller.trigger,
            own: self.mechanisms.get(name),
        }
    }

    /// `mechanism` built from `registry`, after checking every `[mechanisms.<name>]` table
    /// (each must belong to a registered mechanism and parse, used or not).
    pub(super) fn mechanism_in(&self, registry: &Registry) -> Result<Mechanism, ScenarioError> {
        for name in self.mechanisms.keys() {
            let field = format!("mechanisms.{name}");
            let e = registry.lookup(name).map_err(|s| error(&field, s))?;
            e.build(self.param_source(name)).map_err(|s| error(&field, s))?;
        }
        let name = self.mechanism.name();
        let e = registry.lookup(name).map_err(|s| error("mechanism", s))?;
        e.build(self.param_source(name)).map_err(|s| error(&e.table_path(), s))
    }

    /// The value of `entry`'s tunable weight here (its default where the scenario does not
    /// set it); `None` when the mechanism declares no weight.
    pub fn weight(&self, entry: &Entry) -> Result<Option<f64>, ScenarioError> {
        let Some(w) = entry.meta().weight else {
            return Ok(None);
        };
        let t = entry
            .params(self.param_source(entry.name()))
            .map_err(|s| error(&entry.table_path(), s))?;
        match t.get(w.key).and_then(toml::Value::as_float) {
            Some(v) => Ok(Some(v)),
            None => Err(not_a_float(entry, w.key)),
        }
    }

    /// Sets `entry`'s tunable weight to `value` (an error if it declares none).
    pub fn set_weight(&mut self, entry: &Entry, value: f64) -> Result<(), ScenarioError> {
        let Some(w) = entry.meta().weight else {
            return Err(invalid(entry.name(), "declares no tunable weight"));
        };
        let path = entry.table_path();
        let value = toml::Value::Float(value);
        match entry.table() {
            ParamTable::Own => {
                let t = self
                    .mechanisms
                    .entry(entry.name())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                match t.as_table_mut() {
                    Some(t) => t.insert(w.key.to_string(), value),
                    None => return Err(invalid(path, "must be a table")),
                };
            }
            ParamTable::Shared => {
                let mut t = toml::Table::try_from(self.controller.trigger).map_err(|source| {
                    error(
                        &path,
                        MechanismError::Encode {
                            table: path.clone(),
                            source,
                        },
                    )
                })?;
                t.insert(w.key.to_string(), value);
                self.controller.trigger = t.try_into().map_err(|source| {
                    error(
                        &path,
                        MechanismError::Params {
                            table: path.clone(),
                            source,
                        },
                    )
                })?;
            }
        }
        // A weight that is no float parameter is the mechanism's mistake: say so here.
        self.weight(entry).map(|_| ())
    }
}

fn not_a_float(entry: &Entry, key: &str) -> ScenarioError {
    invalid(
        format!("{}.{key}", entry.table_path()),
        format!("{}'s tunable weight is not a float parameter", entry.name()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(toml: &str) -> String {
        match Scenario::from_toml(toml, "f.toml").and_then(|s| s.resolve()) {
            Ok(_) => panic!("accepted: {toml}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn mechanism_errors_name_the_field() {
        for (toml, needle) in [
            (
                "mechanism = \"fast\"",
                "invalid mechanism: no mechanism 'fast' is registered",
            ),
            ("mechanism = \"Fast\"", "mechanism"),
            (
                "[mechanisms.fast]\nx = 1",
                "invalid mechanisms.fast: no mechanism 'fast'",
            ),
            (
                "[mechanisms.dstcm]\nsigma1 = 1.0",
                "invalid mechanisms.dstcm: dstcm reads its parameters",
            ),
            ("[mechanisms.none]\nx = 1", "invalid mechanisms.none: unknown field `x`"),
        ] {
            let e = err_of(toml);
            assert!(e.contains(needle), "{toml:?} → {e:?}");
            assert!(!e.contains('\n'), "one line: {e:?}");
        }
    }

    #[test]
    fn the_shared_weight_is_sigma1() {
        let r = Registry::builtin();
        let mut s = Scenario::default();
        let detcm = r.get("detcm").unwrap();
        assert_eq!(s.weight(detcm).unwrap(), Some(0.001));
        assert_eq!(s.weight(r.get("dstcm").unwrap()).unwrap(), None);
        s.set_weight(detcm, 25_500.0).unwrap();
        let mut by_hand = Scenario::default();
        by_hand.controller.trigger.sigma1 = 25_500.0;
        assert_eq!(s, by_hand);
        assert!(s.set_weight(r.get("periodic").unwrap(), 1.0).is_err());
    }
}
