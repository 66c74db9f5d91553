//! `trajectory.csv` read back as typed rows.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use dstc_core::control::Telemetry;
use dstc_core::model::{Controls, UavState};

use super::csv::{open_file, At, CsvReader, Header};
use super::ReadError;
use crate::output::{row_fields, trajectory_header, RowFields, ROW_FIELDS};

/// One row of `trajectory.csv`: UAV `uav` at step `step` (time `t`, s), with what the writer
/// took it from ([`TrajectoryWriter::row`](crate::output::TrajectoryWriter::row)): the state
/// (SI, rad), its agent's telemetry and the controls. The telemetry's trigger masks
/// (`monitored_mask`, `fired_mask`) are not in the file and read as 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectoryRow {
    pub step: u64,
    pub t: f64,
    pub uav: u32,
    pub state: UavState,
    pub telemetry: Telemetry,
    pub controls: Controls,
}

impl TrajectoryRow {
    /// The row of the [`RowFields`] written for UAV `uav` at step `step` — the inverse of
    /// [`row_fields`].
    pub fn from_fields(step: u64, t: f64, uav: u32, f: &RowFields) -> Self {
        let arr = |i: usize| -> [f64; 3] { [f[i], f[i + 1], f[i + 2]] };
        let per_channel = |q: usize| -> [f64; 4] { [0, 1, 2, 3].map(|c| f[17 + 5 * c + q]) };
        let mut state = [0.0; 12];
        state.copy_from_slice(&f[..12]);
        let telemetry = Telemetry {
            airspeed_mps: f[12],
            v_ref_mps: f[13],
            att_ref_deg: arr(14),
            e: per_channel(0),
            big_e: per_channel(1),
            lower: per_channel(2),
            upper: per_channel(3),
            upsilon: per_channel(4),
            e_omega_dps: arr(37),
            omega_d_dps: arr(40),
            phi_hat_v: f[43],
            phi_hat_omega: f[44],
            monitored_mask: 0,
            fired_mask: 0,
        };
        let controls = Controls {
            thrust_n: f[45],
            surfaces_rad: arr(46).into(),
        };
        Self {
            step,
            t,
            uav,
            state: UavState::from_array(&state),
            telemetry,
            controls,
        }
    }

    /// The values after `step,t,uav`, in the file's column order (see [`field_index`]).
    pub fn fields(&self) -> RowFields {
        row_fields(&self.state, &self.telemetry, &self.controls)
    }
}

/// Index into [`TrajectoryRow::fields`] of the column called `name` (`"x"` → 0, `"Px"` → 45);
/// `None` for `step`, `t`, `uav` and unknown names.
pub fn field_index(name: &str) -> Option<usize> {
    trajectory_header().split(',').skip(3).position(|c| c == name)
}

/// Reads `trajectory.csv` row by row (see the [module](super) for what it checks).
pub type TrajectoryReader<R = BufReader<File>> = CsvReader<TrajectoryRow, R>;

impl TrajectoryReader {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        Self::new(open_file(path, 1 << 20)?, path)
    }
}

impl<R: BufRead> TrajectoryReader<R> {
    /// Reads the header from `r`; `path` is the name errors give the file. The columns are the
    /// writer's: `step`, `t`, `uav`, then the [`RowFields`].
    pub fn new(r: R, path: &Path) -> Result<Self, ReadError> {
        let names: Vec<String> = trajectory_header().split(',').map(str::to_string).collect();
        debug_assert_eq!(names.len(), 3 + ROW_FIELDS);
        CsvReader::with(r, path, names, parse_row)
    }
}

/// One line of `trajectory.csv` as its row.
fn parse_row(header: &mut Header, line: &str, at: &At, names: &[String]) -> Result<TrajectoryRow, ReadError> {
    let (mut step, mut t, mut uav) = (0, 0.0, 0);
    let mut f = [0.0; ROW_FIELDS];
    header.fields(line, at, |w, text| {
        match w {
            0 => step = at.int(&names[0], text)?,
            1 => t = at.float(&names[1], text)?,
            2 => uav = at.int(&names[2], text)?,
            _ => f[w - 3] = at.float(&names[w], text)?,
        }
        Ok(())
    })?;
    Ok(TrajectoryRow::from_fields(step, t, uav, &f))
}

/// Every row of UAV `uav` in `trajectory.csv`, in step order (one pass over the file).
pub fn uav_rows(path: &Path, uav: u32) -> Result<Vec<TrajectoryRow>, ReadError> {
    let mut out = Vec::new();
    for row in TrajectoryReader::open(path)? {
        let row = row?;
        if row.uav == uav {
            out.push(row);
        }
    }
    Ok(out)
}
