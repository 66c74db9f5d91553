//! `triggers.csv` read back as typed rows.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use super::csv::{Header, Lines};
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
pub struct TriggerReader<R = BufReader<File>> {
    lines: Lines<R>,
    header: Header,
    failed: bool,
}

impl TriggerReader {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let f = File::open(path).map_err(|source| ReadError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        Self::new(BufReader::with_capacity(1 << 16, f), path)
    }
}

impl<R: BufRead> TriggerReader<R> {
    /// Reads the header from `r`; `path` is the name errors give the file.
    pub fn new(r: R, path: &Path) -> Result<Self, ReadError> {
        let mut lines = Lines::new(r, path);
        let header = Header::read(&mut lines, &COLUMNS)?;
        Ok(Self {
            lines,
            header,
            failed: false,
        })
    }

    pub fn path(&self) -> &Path {
        self.lines.path()
    }

    /// 1-based number of the line of the row last returned.
    pub fn line(&self) -> u64 {
        self.lines.line()
    }

    /// The next row, `None` at the end of the file.
    pub fn next_row(&mut self) -> Result<Option<TriggerRow>, ReadError> {
        let Some((line, at)) = self.lines.next()? else {
            return Ok(None);
        };
        let mut row = TriggerRow {
            step: 0,
            t: 0.0,
            uav: 0,
            channel: Channel::Velocity,
            value: 0.0,
        };
        self.header.fields(line, at, |w, text| {
            match w {
                0 => row.step = at.int(COLUMNS[0], text)?,
                1 => row.t = at.float(COLUMNS[1], text)?,
                2 => row.uav = at.int(COLUMNS[2], text)?,
                3 => {
                    row.channel = Channel::from_name(text).ok_or_else(|| ReadError::Channel {
                        path: at.path.clone(),
                        line: at.line,
                        text: text.to_string(),
                    })?
                }
                _ => row.value = at.float(COLUMNS[4], text)?,
            }
            Ok(())
        })?;
        Ok(Some(row))
    }
}

/// The rows in file order; after an error, nothing more.
impl<R: BufRead> Iterator for TriggerReader<R> {
    type Item = Result<TriggerRow, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let r = self.next_row();
        self.failed = r.is_err();
        r.transpose()
    }
}
