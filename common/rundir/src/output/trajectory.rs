//! `trajectory.csv`: its columns, the values of a row, and the writer that formats and hashes
//! the rows.

use sha2::{Digest, Sha256};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use dstc_core::control::Telemetry;
use dstc_core::model::{Controls, UavState};
use dstc_core::CHANNELS;

use super::line::{put, Line};

/// Header of `trajectory.csv`: step, time, UAV, the 12 states (SI, rad, NED, body), then
/// airspeed, commands, per-channel errors and boundaries, rate quantities, adaptive estimates
/// and the controls.
pub fn trajectory_header() -> String {
    let mut h = String::from("step,t,uav,x,y,z,u,v,w,phi,theta,psi,p,q,r,V,V_r,phi_r,theta_r,psi_r");
    for ch in CHANNELS {
        for q in ["e", "E", "L", "U", "upsilon"] {
            h.push_str(&format!(",{q}_{ch}"));
        }
    }
    h.push_str(",e_omega_p,e_omega_q,e_omega_r,omega_d_p,omega_d_q,omega_d_r,phi_hat_v,phi_hat_omega,Px,delta_a,delta_e,delta_r");
    h
}

/// The values of a trajectory row after `step,t,uav`, in the columns' order: the 12 states
/// (hashed), then telemetry and controls.
pub type RowFields = [f64; ROW_FIELDS];
pub const ROW_FIELDS: usize = 49;

/// The [`RowFields`] of UAV state `s` with what its agent computed from it.
pub fn row_fields(s: &UavState, tel: &Telemetry, u: &Controls) -> RowFields {
    let mut f = [0.0; ROW_FIELDS];
    let mut i = 0;
    let mut put = |x: f64| {
        f[i] = x;
        i += 1;
    };
    s.to_array().into_iter().for_each(&mut put);
    put(tel.airspeed_mps);
    put(tel.v_ref_mps);
    tel.att_ref_deg.into_iter().for_each(&mut put);
    for c in 0..4 {
        [tel.e[c], tel.big_e[c], tel.lower[c], tel.upper[c], tel.upsilon[c]]
            .into_iter()
            .for_each(&mut put);
    }
    tel.e_omega_dps
        .iter()
        .chain(tel.omega_d_dps.iter())
        .copied()
        .for_each(&mut put);
    [
        tel.phi_hat_v,
        tel.phi_hat_omega,
        u.thrust_n,
        u.surfaces_rad.x,
        u.surfaces_rad.y,
        u.surfaces_rad.z,
    ]
    .into_iter()
    .for_each(&mut put);
    debug_assert_eq!(i, ROW_FIELDS);
    f
}

/// Writes `trajectory.csv` row by row and hashes the 12 state columns as little-endian f64.
pub struct TrajectoryWriter {
    out: BufWriter<File>,
    sha: Sha256,
    rows: u64,
    dt: f64,
    buf: zmij::Buffer,
    ints: itoa::Buffer,
    /// The row being formatted: one `write_all` per row instead of one per field.
    line: Line,
}

impl TrajectoryWriter {
    pub fn create(path: &Path, dt: f64) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 20, File::create(path)?);
        writeln!(out, "{}", trajectory_header())?;
        Ok(Self {
            out,
            sha: Sha256::new(),
            rows: 0,
            dt,
            buf: zmij::Buffer::new(),
            ints: itoa::Buffer::new(),
            line: Line::new(),
        })
    }

    /// One row: UAV `uav` at step `k`.
    pub fn row(&mut self, k: u64, uav: u32, s: &UavState, tel: &Telemetry, u: &Controls) -> io::Result<()> {
        self.fields(k, uav, &row_fields(s, tel, u))
    }

    /// One row from its [`row_fields`].
    pub fn fields(&mut self, k: u64, uav: u32, f: &RowFields) -> io::Result<()> {
        for x in &f[..12] {
            self.sha.update(x.to_le_bytes());
        }
        let (line, b) = (&mut self.line, &mut self.buf);
        line.clear();
        line.push(self.ints.format(k).as_bytes());
        put(line, b, k as f64 * self.dt);
        line.byte(b',');
        line.push(self.ints.format(uav).as_bytes());
        for &x in f {
            put(line, b, x);
        }
        line.byte(b'\n');
        self.out.write_all(line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the file and returns the hex SHA-256 of the state columns.
    pub fn finish(mut self) -> io::Result<String> {
        self.out.flush()?;
        Ok(hex(&self.sha.finalize()))
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
