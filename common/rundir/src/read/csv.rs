//! What both CSV readers share: the reader itself ([`CsvReader`]: open, header, the row loop),
//! lines with their numbers, the header's columns by name, and field parsing with errors that
//! name the file, the line and the column.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::ReadError;

/// Reads one of the run directory's CSV files row by row (see the [module](super) for what it
/// checks). `T` is the file's row: [`TrajectoryReader`](super::TrajectoryReader) and
/// [`TriggerReader`](super::TriggerReader) are this reader of their rows.
pub struct CsvReader<T, R = BufReader<File>> {
    lines: Lines<R>,
    header: Header,
    /// The columns the row is made of, in the order `parse` numbers them (errors name them).
    names: Vec<String>,
    parse: ParseRow<T>,
    failed: bool,
}

/// Makes a row of one line: its wanted fields come from [`Header::fields`], each named by
/// `names[w]` (the reader's columns).
pub(super) type ParseRow<T> = fn(header: &mut Header, line: &str, at: &At, names: &[String]) -> Result<T, ReadError>;

/// Opens `path` for a reader, with a read buffer of `capacity` bytes.
pub(super) fn open_file(path: &Path, capacity: usize) -> Result<BufReader<File>, ReadError> {
    let f = File::open(path).map_err(|source| ReadError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(BufReader::with_capacity(capacity, f))
}

impl<T, R: BufRead> CsvReader<T, R> {
    /// Reads the header (which must have every column of `names`) from `r`; `path` is the name
    /// errors give the file.
    pub(super) fn with(r: R, path: &Path, names: Vec<String>, parse: ParseRow<T>) -> Result<Self, ReadError> {
        let mut lines = Lines::new(r, path);
        let header = Header::read(&mut lines, &names)?;
        Ok(Self {
            lines,
            header,
            names,
            parse,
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
    pub fn next_row(&mut self) -> Result<Option<T>, ReadError> {
        let Some((line, at)) = self.lines.next()? else {
            return Ok(None);
        };
        (self.parse)(&mut self.header, line, at, &self.names).map(Some)
    }
}

/// The rows in file order; after an error, nothing more.
impl<T, R: BufRead> Iterator for CsvReader<T, R> {
    type Item = Result<T, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let r = self.next_row();
        self.failed = r.is_err();
        r.transpose()
    }
}

/// Where a reader is: the file and the 1-based number of the line it holds.
pub(super) struct At {
    pub path: PathBuf,
    pub line: u64,
}

impl At {
    /// Field `text` of column `column` as a float.
    pub fn float(&self, column: &str, text: &str) -> Result<f64, ReadError> {
        text.parse().map_err(|source| ReadError::Number {
            path: self.path.clone(),
            line: self.line,
            column: column.to_string(),
            text: text.to_string(),
            source,
        })
    }

    /// Field `text` of column `column` as an unsigned integer.
    pub fn int<T: FromStr<Err = std::num::ParseIntError>>(&self, column: &str, text: &str) -> Result<T, ReadError> {
        text.parse().map_err(|source| ReadError::Integer {
            path: self.path.clone(),
            line: self.line,
            column: column.to_string(),
            text: text.to_string(),
            source,
        })
    }
}

/// A CSV file line by line; empty lines are skipped, every line must end with a newline.
pub(super) struct Lines<R> {
    r: R,
    buf: Vec<u8>,
    at: At,
}

impl<R: BufRead> Lines<R> {
    pub fn new(r: R, path: &Path) -> Self {
        Self {
            r,
            buf: Vec::with_capacity(2048),
            at: At {
                path: path.to_path_buf(),
                line: 0,
            },
        }
    }

    pub fn path(&self) -> &Path {
        &self.at.path
    }

    /// Number of the line last returned (0 before the first).
    pub fn line(&self) -> u64 {
        self.at.line
    }

    /// The next non-empty line without its line ending, and where it is; `None` at the end.
    pub fn next(&mut self) -> Result<Option<(&str, &At)>, ReadError> {
        loop {
            self.buf.clear();
            let n = self
                .r
                .read_until(b'\n', &mut self.buf)
                .map_err(|source| ReadError::Read {
                    path: self.at.path.clone(),
                    line: self.at.line + 1,
                    source,
                })?;
            if n == 0 {
                return Ok(None);
            }
            self.at.line += 1;
            if self.buf.pop() != Some(b'\n') {
                return Err(ReadError::Truncated {
                    path: self.at.path.clone(),
                    line: self.at.line,
                });
            }
            if self.buf.last() == Some(&b'\r') {
                self.buf.pop();
            }
            if !self.buf.is_empty() {
                break;
            }
        }
        match std::str::from_utf8(&self.buf) {
            Ok(s) => Ok(Some((s, &self.at))),
            Err(source) => Err(ReadError::Utf8 {
                path: self.at.path.clone(),
                line: self.at.line,
                source,
            }),
        }
    }
}

/// The header of a CSV file mapped onto the columns a reader wants.
pub(super) struct Header {
    /// Per column of the file: the index of the wanted column it holds, if it is one.
    slots: Vec<Option<usize>>,
    /// Scratch: the byte offsets of the commas of the line being split.
    commas: Vec<usize>,
}

impl Header {
    /// Reads the header line of `lines`, which must name every column of `wanted` (the first
    /// of duplicate names counts; other columns are ignored).
    pub fn read<R: BufRead>(lines: &mut Lines<R>, wanted: &[impl AsRef<str>]) -> Result<Self, ReadError> {
        let path = lines.path().to_path_buf();
        let Some((line, _)) = lines.next()? else {
            return Err(ReadError::Empty { path });
        };
        let names: Vec<&str> = line.split(',').collect();
        let mut slots = vec![None; names.len()];
        for (w, want) in wanted.iter().enumerate() {
            let Some(i) = names.iter().position(|n| *n == want.as_ref()) else {
                return Err(ReadError::MissingColumn {
                    path,
                    column: want.as_ref().to_string(),
                });
            };
            slots[i] = Some(w);
        }
        Ok(Self {
            commas: Vec::with_capacity(slots.len()),
            slots,
        })
    }

    /// Calls `put(wanted column, field)` for each wanted field of `line`, in file order, after
    /// checking the line has as many fields as the header.
    pub fn fields<'l>(
        &mut self,
        line: &'l str,
        at: &At,
        mut put: impl FnMut(usize, &'l str) -> Result<(), ReadError>,
    ) -> Result<(), ReadError> {
        self.commas.clear();
        commas(line.as_bytes(), &mut self.commas);
        let found = self.commas.len() + 1;
        if found != self.slots.len() {
            return Err(ReadError::FieldCount {
                path: at.path.clone(),
                line: at.line,
                found,
                expected: self.slots.len(),
            });
        }
        let mut start = 0;
        let ends = self.commas.iter().copied().chain([line.len()]);
        for (end, slot) in ends.zip(&self.slots) {
            if let Some(w) = slot {
                // Commas are ASCII: every offset is a char boundary.
                put(*w, &line[start..end])?;
            }
            start = end + 1;
        }
        Ok(())
    }
}

/// Appends the offsets of the commas of `b` to `out`, eight bytes at a time (three times as
/// fast as `str::split` on these lines, where splitting cost as much as parsing the floats).
fn commas(b: &[u8], out: &mut Vec<usize>) {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    let mut chunks = b.chunks_exact(8);
    for (k, chunk) in chunks.by_ref().enumerate() {
        let mut word = [0; 8];
        word.copy_from_slice(chunk);
        // A byte of `x` is zero where `b` has a comma; `m` has the top bit of exactly those
        // bytes set (no carry crosses a byte: each sum is at most 0xfe).
        let x = u64::from_le_bytes(word) ^ 0x2c2c_2c2c_2c2c_2c2c;
        let mut m = !(((x & LOW7).wrapping_add(LOW7)) | x | LOW7);
        while m != 0 {
            out.push(8 * k + (m.trailing_zeros() / 8) as usize);
            m &= m - 1;
        }
    }
    let tail = b.len() - chunks.remainder().len();
    out.extend((tail..b.len()).filter(|&i| b[i] == b','));
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    proptest! {
        /// The commas found eight bytes at a time are those of a plain search.
        #[test]
        fn commas_are_found_exactly(b in proptest::collection::vec(prop_oneof![Just(b','), any::<u8>()], 0..80)) {
            let mut found = Vec::new();
            super::commas(&b, &mut found);
            let want: Vec<usize> = (0..b.len()).filter(|&i| b[i] == b',').collect();
            prop_assert_eq!(found, want);
        }
    }
}
