//! The four triggered channels of a UAV, as the run directory names them.

use serde::{Deserialize, Serialize};

use dstc_core::CHANNELS;

/// One triggered channel: `"velocity"`, `"roll"`, `"pitch"` or `"yaw"` (the names of
/// [`CHANNELS`], in `triggers.csv` and as the per-channel keys of `summary.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Channel {
    Velocity,
    Roll,
    Pitch,
    Yaw,
}

impl Channel {
    /// In the order of [`CHANNELS`] (arrays, CSV columns, JSON).
    pub const ALL: [Channel; 4] = [Channel::Velocity, Channel::Roll, Channel::Pitch, Channel::Yaw];

    /// Index into [`CHANNELS`] and the per-channel arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The channel of index `c` (`None` beyond 3).
    pub fn from_index(c: usize) -> Option<Self> {
        Self::ALL.get(c).copied()
    }

    /// The channel called `name`, as written.
    pub fn from_name(name: &str) -> Option<Self> {
        CHANNELS.iter().position(|c| *c == name).and_then(Self::from_index)
    }

    /// The name written in the files.
    pub fn as_str(self) -> &'static str {
        CHANNELS[self.index()]
    }
}

impl std::fmt::Display for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_are_named_as_written() {
        for (c, name) in Channel::ALL.into_iter().zip(CHANNELS) {
            assert_eq!(c.as_str(), name);
            assert_eq!(Channel::from_name(name), Some(c));
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{name}\""));
            assert_eq!(format!("{c:>9}"), format!("{name:>9}"));
        }
        assert_eq!(Channel::from_name("thrust"), None);
        assert_eq!(Channel::from_index(4), None);
    }
}
