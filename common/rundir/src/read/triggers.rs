//! `triggers.csv` read back as typed rows.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use super::csv::{open_file, At, CsvReader, Header};
use super::{Channel, ReadError};

/// The columns of `triggers.csv`, as [`TriggerLog`](crate::output::TriggerLog) writes them.
const COLUMNS: [&str; 5] = ["step", "t", "uav", "channel", "value"];

/// One row of `triggers.csv`: UAV `uav` broadcast `value` on `channel` at step `step` (time
/// `t`, s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriggerRow {
    pub step: u64,
    pub t: f64,
    pub uav: u32,
    pub channel: Channel,
    pub value: f64,
}

/// Reads `triggers.csv` row by row (see the [module](super) for what it checks).
pub type TriggerReader<R = BufReader<File>> = CsvReader<TriggerRow, R>;

impl TriggerReader {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        Self::new(open_file(path, 1 << 16)?, path)
    }
}

impl<R: BufRead> TriggerReader<R> {
    /// Reads the header from `r`; `path` is the name errors give the file.
    pub fn new(r: R, path: &Path) -> Result<Self, ReadError> {
        CsvReader::with(r, path, COLUMNS.map(str::to_string).to_vec(), parse_row)
    }
}

/// One line of `triggers.csv` as its row.
fn parse_row(header: &mut Header, line: &str, at: &At, names: &[String]) -> Result<TriggerRow, ReadError> {
    let mut row = TriggerRow {
        step: 0,
        t: 0.0,
        uav: 0,
        channel: Channel::Velocity,
        value: 0.0,
    };
    header.fields(line, at, |w, text| {
        match w {
            0 => row.step = at.int(&names[0], text)?,
            1 => row.t = at.float(&names[1], text)?,
            2 => row.uav = at.int(&names[2], text)?,
            3 => {
                row.channel = Channel::from_name(text).ok_or_else(|| ReadError::Channel {
                    path: at.path.clone(),
                    line: at.line,
                    text: text.to_string(),
                })?
            }
            _ => row.value = at.float(&names[4], text)?,
        }
        Ok(())
    })?;
    Ok(row)
}
