//! [`TrajectorySpool`]: `trajectory.csv`'s rows spooled as raw bits during the run, formatted
//! after it.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use dstc_core::control::Telemetry;
use dstc_core::model::{Controls, UavState};

use super::trajectory::{row_fields, TrajectoryWriter, ROW_FIELDS};

/// Spools `trajectory.csv`'s rows as raw bits and writes the CSV from them at the end.
///
/// A row costs ≈ 1.4 µs to format in a warm loop and 2–3 µs on a machine whose cores are
/// saturated by a swarm's processes, where it competes with the agents for the CPUs: the plant
/// of a multi-process run therefore only copies each row's [`RowFields`](super::RowFields) (404 bytes, little
/// endian, exact) into `trajectory.spool` while the swarm flies, and [`finish`](Self::finish)
/// formats them with [`TrajectoryWriter`] after the last step — the same bytes, the same hash.
/// Dropped without `finish` (an error ended the run), it still writes the CSV of the rows it
/// has, as the direct writer would have left them.
pub struct TrajectorySpool {
    inner: Option<Spool>,
}

struct Spool {
    out: BufWriter<File>,
    spool: std::path::PathBuf,
    csv: std::path::PathBuf,
    dt: f64,
    rows: u64,
}

/// Bytes of one spooled row: step (u64), UAV (u32), the fields (f64), little endian.
pub const SPOOL_RECORD: usize = 8 + 4 + 8 * ROW_FIELDS;

impl TrajectorySpool {
    /// Spools into `<csv>.spool` (removed once the CSV is written).
    pub fn create(csv: &Path, dt: f64) -> io::Result<Self> {
        let spool = csv.with_extension("spool");
        let out = BufWriter::with_capacity(1 << 16, File::create(&spool)?);
        Ok(Self {
            inner: Some(Spool {
                out,
                spool,
                csv: csv.to_path_buf(),
                dt,
                rows: 0,
            }),
        })
    }

    /// One row: UAV `uav` at step `k`.
    pub fn row(&mut self, k: u64, uav: u32, s: &UavState, tel: &Telemetry, u: &Controls) -> io::Result<()> {
        let Some(sp) = self.inner.as_mut() else {
            return Err(io::Error::other("trajectory spool already finished"));
        };
        let mut rec = [0u8; SPOOL_RECORD];
        rec[..8].copy_from_slice(&k.to_le_bytes());
        rec[8..12].copy_from_slice(&uav.to_le_bytes());
        for (chunk, x) in rec[12..].chunks_exact_mut(8).zip(row_fields(s, tel, u)) {
            chunk.copy_from_slice(&x.to_le_bytes());
        }
        sp.out.write_all(&rec)?;
        sp.rows += 1;
        Ok(())
    }

    pub fn rows(&self) -> u64 {
        self.inner.as_ref().map_or(0, |sp| sp.rows)
    }

    /// Writes `trajectory.csv` from the spool, removes the spool, and returns the hex SHA-256
    /// of the state columns.
    pub fn finish(mut self) -> io::Result<String> {
        match self.inner.take() {
            Some(sp) => sp.render(),
            None => Err(io::Error::other("trajectory spool already finished")),
        }
    }
}

impl Spool {
    fn render(self) -> io::Result<String> {
        let Spool {
            out,
            spool,
            csv,
            dt,
            rows,
        } = self;
        drop(out.into_inner().map_err(|e| e.into_error())?);
        let mut inp = io::BufReader::with_capacity(1 << 16, File::open(&spool)?);
        let mut w = TrajectoryWriter::create(&csv, dt)?;
        let mut rec = [0u8; SPOOL_RECORD];
        let mut f = [0.0; ROW_FIELDS];
        for _ in 0..rows {
            io::Read::read_exact(&mut inp, &mut rec)?;
            let k = u64::from_le_bytes(rec[..8].try_into().map_err(io::Error::other)?);
            let uav = u32::from_le_bytes(rec[8..12].try_into().map_err(io::Error::other)?);
            for (x, chunk) in f.iter_mut().zip(rec[12..].chunks_exact(8)) {
                *x = f64::from_le_bytes(chunk.try_into().map_err(io::Error::other)?);
            }
            w.fields(k, uav, &f)?;
        }
        let sha = w.finish()?;
        std::fs::remove_file(&spool)?;
        Ok(sha)
    }
}

impl Drop for TrajectorySpool {
    fn drop(&mut self) {
        if let Some(sp) = self.inner.take() {
            let _ = sp.render();
        }
    }
}
