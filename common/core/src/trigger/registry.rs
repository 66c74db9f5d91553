//! The registry of mechanisms: name → constructor, parameter table and metadata.

use std::borrow::Cow;
use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::paper::{Detcm, Dstcm, Periodic, Setcm, Silent};
use super::{Mechanism, Meta, ParamTable, TriggerMechanism, TriggerParams};

/// Every mechanism the binaries know (`swarm`, the agents), in the order reports list them.
/// A new mechanism is one more line here.
fn builtin_entries() -> Vec<Entry> {
    vec![
        Entry::of::<Dstcm>(),
        Entry::of::<Detcm>(),
        Entry::of::<Setcm>(),
        Entry::of::<Periodic>(),
        Entry::of::<Silent>(),
    ]
}

/// The name of a mechanism as a scenario gives it (`mechanism = "dstcm"`). Any well-formed
/// name parses; whether it is registered is checked when the scenario resolves.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct MechanismName(Cow<'static, str>);

impl MechanismName {
    pub const fn from_static(name: &'static str) -> Self {
        Self(Cow::Borrowed(name))
    }

    pub fn name(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for MechanismName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl PartialEq<str> for MechanismName {
    fn eq(&self, other: &str) -> bool {
        self.0 == other
    }
}

impl PartialEq<&str> for MechanismName {
    fn eq(&self, other: &&str) -> bool {
        self.0 == *other
    }
}

/// Lowercase ASCII letters, digits, `-` and `_`, starting with a letter.
fn well_formed(name: &str) -> bool {
    name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
}

impl FromStr for MechanismName {
    type Err = RegistryError;
    fn from_str(s: &str) -> Result<Self, RegistryError> {
        if well_formed(s) {
            Ok(Self(Cow::Owned(s.to_string())))
        } else {
            Err(RegistryError::BadName(s.to_string()))
        }
    }
}

/// Error of building a registry or of naming a mechanism.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum RegistryError {
    #[error("mechanism name '{0}' is not lowercase letters, digits, '-' and '_' starting with a letter")]
    BadName(String),
    #[error("a mechanism named '{0}' is registered already")]
    Duplicate(String),
}

/// Error of resolving a scenario's mechanism or reading a mechanism's parameters. The
/// messages leave out where: [`MechanismError::field`] says which table or key.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MechanismError {
    #[error("no mechanism '{name}' is registered (registered: {registered})")]
    Unknown { name: String, registered: String },
    #[error("{name} reads its parameters from [controller.trigger], not from a table of its own")]
    SharedTable { name: String },
    #[error("{}", source.message().trim_end())]
    Params {
        table: String,
        #[source]
        source: toml::de::Error,
    },
    #[error("cannot encode the parameters: {source}")]
    Encode {
        table: String,
        #[source]
        source: toml::ser::Error,
    },
    #[error("{reason}")]
    Invalid { table: String, key: String, reason: String },
}

impl MechanismError {
    /// The dotted scenario path of the table or key at fault, where the error knows it.
    pub fn field(&self) -> Option<String> {
        match self {
            Self::Unknown { .. } | Self::SharedTable { .. } => None,
            Self::Params { table, .. } | Self::Encode { table, .. } => Some(table.clone()),
            Self::Invalid { table, key, .. } => Some(format!("{table}.{key}")),
        }
    }
}

/// The tables a mechanism's parameters may come from in a scenario.
#[derive(Clone, Copy, Debug)]
pub struct ParamSource<'a> {
    /// `[controller.trigger]`.
    pub trigger: &'a TriggerParams,
    /// `[mechanisms.<name>]`, if the scenario has it.
    pub own: Option<&'a toml::Value>,
}

/// One registered mechanism: its name, metadata, where its parameters live, and how to build
/// it. Made from the mechanism's type by [`Entry::of`].
#[derive(Clone, Copy)]
pub struct Entry {
    name: &'static str,
    meta: Meta,
    table: ParamTable,
    build: fn(ParamSource<'_>) -> Result<Mechanism, MechanismError>,
    params: fn(ParamSource<'_>) -> Result<toml::Table, MechanismError>,
    defaults: fn() -> Result<toml::Table, MechanismError>,
}

impl Entry {
    pub fn of<M: TriggerMechanism>() -> Self {
        Self {
            name: M::NAME,
            meta: M::META,
            table: M::TABLE,
            build: build::<M>,
            params: effective::<M>,
            defaults: defaults::<M>,
        }
    }

    pub fn name(&self) -> &'static str {
        self.name
    }

    pub fn meta(&self) -> &Meta {
        &self.meta
    }

    pub fn table(&self) -> ParamTable {
        self.table
    }

    /// The dotted path of the parameter table in a scenario.
    pub fn table_path(&self) -> String {
        table_path(self.name, self.table)
    }

    /// The mechanism with the parameters of `src`, checked.
    pub fn build(&self, src: ParamSource<'_>) -> Result<Mechanism, MechanismError> {
        (self.build)(src)
    }

    /// The parameters `src` gives this mechanism, every key present (defaults filled in).
    pub fn params(&self, src: ParamSource<'_>) -> Result<toml::Table, MechanismError> {
        (self.params)(src)
    }

    /// The default parameter table.
    pub fn defaults(&self) -> Result<toml::Table, MechanismError> {
        (self.defaults)()
    }
}

impl fmt::Debug for Entry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Entry")
            .field("name", &self.name)
            .field("table", &self.table)
            .finish_non_exhaustive()
    }
}

fn table_path(name: &str, table: ParamTable) -> String {
    match table {
        ParamTable::Own => format!("mechanisms.{name}"),
        ParamTable::Shared => "controller.trigger".into(),
    }
}

/// Reads `M`'s parameters from the table it declares.
fn parse<M: TriggerMechanism>(src: ParamSource<'_>) -> Result<M::Params, MechanismError> {
    let table = table_path(M::NAME, M::TABLE);
    let value = match (M::TABLE, src.own) {
        (ParamTable::Own, None) => return Ok(M::Params::default()),
        (ParamTable::Own, Some(v)) => v.clone(),
        (ParamTable::Shared, Some(_)) => {
            return Err(MechanismError::SharedTable { name: M::NAME.into() });
        }
        (ParamTable::Shared, None) => toml::Value::try_from(src.trigger).map_err(|source| MechanismError::Encode {
            table: table.clone(),
            source,
        })?,
    };
    let p: M::Params = value.try_into().map_err(|source| MechanismError::Params {
        table: table.clone(),
        source,
    })?;
    M::check(&p).map_err(|e| MechanismError::Invalid {
        table,
        key: e.key,
        reason: e.reason,
    })?;
    Ok(p)
}

fn encode<M: TriggerMechanism>(p: &M::Params) -> Result<toml::Table, MechanismError> {
    toml::Table::try_from(p).map_err(|source| MechanismError::Encode {
        table: table_path(M::NAME, M::TABLE),
        source,
    })
}

fn build<M: TriggerMechanism>(src: ParamSource<'_>) -> Result<Mechanism, MechanismError> {
    Ok(Mechanism::of::<M>(parse::<M>(src)?))
}

fn effective<M: TriggerMechanism>(src: ParamSource<'_>) -> Result<toml::Table, MechanismError> {
    encode::<M>(&parse::<M>(src)?)
}

fn defaults<M: TriggerMechanism>() -> Result<toml::Table, MechanismError> {
    encode::<M>(&M::Params::default())
}

/// Mechanisms by name, in registration order.
#[derive(Clone, Debug, Default)]
pub struct Registry {
    entries: Vec<Entry>,
}

impl Registry {
    /// A registry with no mechanism.
    pub fn empty() -> Self {
        Self::default()
    }

    /// The mechanisms the binaries use: the paper's five, and whatever is added to the list
    /// in this module. Extend a copy with [`Registry::with`] to add one at run time.
    pub fn builtin() -> &'static Registry {
        static BUILTIN: OnceLock<Registry> = OnceLock::new();
        BUILTIN.get_or_init(|| Registry {
            entries: builtin_entries(),
        })
    }

    /// This registry with `entry` added at the end.
    pub fn with(mut self, entry: Entry) -> Result<Self, RegistryError> {
        if !well_formed(entry.name) {
            return Err(RegistryError::BadName(entry.name.into()));
        }
        if self.get(entry.name).is_some() {
            return Err(RegistryError::Duplicate(entry.name.into()));
        }
        self.entries.push(entry);
        Ok(self)
    }

    pub fn get(&self, name: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The entry of `name`, or the error that lists what is registered.
    pub fn lookup(&self, name: &str) -> Result<&Entry, MechanismError> {
        self.get(name).ok_or_else(|| MechanismError::Unknown {
            name: name.into(),
            registered: self.names().collect::<Vec<_>>().join(", "),
        })
    }

    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.entries.iter().map(|e| e.name)
    }

    /// The mechanisms that declare a tunable weight.
    pub fn tunable(&self) -> impl Iterator<Item = &Entry> + '_ {
        self.entries.iter().filter(|e| e.meta.weight.is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_in_report_order_and_names_parse() {
        let r = Registry::builtin();
        // The paper's five first; any mechanism added to the list comes after them.
        assert_eq!(
            r.names().take(5).collect::<Vec<_>>(),
            ["dstcm", "detcm", "setcm", "periodic", "none"]
        );
        for n in r.names() {
            assert_eq!(n.parse::<MechanismName>().unwrap(), n);
        }
        assert!("Fast!".parse::<MechanismName>().is_err());
        let e = r.lookup("fast").unwrap_err().to_string();
        assert!(
            e.contains("'fast'") && e.contains("dstcm, detcm, setcm, periodic, none"),
            "{e}"
        );
        assert_eq!(
            r.tunable().map(|e| e.name()).take(2).collect::<Vec<_>>(),
            ["detcm", "setcm"]
        );
    }

    #[test]
    fn duplicates_are_refused() {
        let r = Registry::builtin().clone();
        assert_eq!(
            r.with(Entry::of::<Dstcm>()).unwrap_err(),
            RegistryError::Duplicate("dstcm".into())
        );
    }

    #[test]
    fn shared_and_own_tables() {
        let p = TriggerParams::default();
        let r = Registry::builtin();
        let dstcm = r.get("dstcm").unwrap();
        assert_eq!(dstcm.table_path(), "controller.trigger");
        let t = dstcm.params(ParamSource { trigger: &p, own: None }).unwrap();
        assert_eq!(t["sigma1"].as_float(), Some(0.001));
        let empty = toml::Value::Table(toml::Table::new());
        let e = dstcm.build(ParamSource {
            trigger: &p,
            own: Some(&empty),
        });
        assert!(matches!(e, Err(MechanismError::SharedTable { .. })));
        let periodic = r.get("periodic").unwrap();
        assert_eq!(periodic.table_path(), "mechanisms.periodic");
        assert!(periodic.defaults().unwrap().is_empty());
        let bad: toml::Value = toml::from_str("x = 1").unwrap();
        let e = periodic
            .build(ParamSource {
                trigger: &p,
                own: Some(&bad),
            })
            .unwrap_err();
        assert_eq!(e.field().as_deref(), Some("mechanisms.periodic"));
        let e = e.to_string();
        assert!(e.contains("unknown field `x`") && !e.contains('\n'), "{e}");
    }
}
