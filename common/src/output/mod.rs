//! Run outputs: `trajectory.csv` (with its SHA-256), `triggers.csv` and `summary.json`.
//! Floats are written in shortest round-trip form, so parsing the CSV gives the exact bits.

mod summary;

pub use summary::{Channels, Divergence, Messages, ProcessUsage, Summary, Timing, UavSummary};

use sha2::{Digest, Sha256};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::control::{Broadcast, Telemetry};
use crate::model::{Controls, UavState};
use crate::CHANNELS;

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

#[inline]
fn put(w: &mut impl Write, buf: &mut ryu::Buffer, x: f64) -> io::Result<()> {
    w.write_all(b",")?;
    w.write_all(format_f64(buf, x).as_bytes())
}

/// `x` in shortest round-trip form (`NaN`, `inf`, `-inf` when not finite).
#[inline]
fn format_f64(buf: &mut ryu::Buffer, x: f64) -> &str {
    if x.is_finite() {
        buf.format_finite(x)
    } else {
        buf.format(x)
    }
}

/// Appends `,x` to a line.
#[inline]
fn push(line: &mut Vec<u8>, buf: &mut ryu::Buffer, x: f64) {
    line.push(b',');
    line.extend_from_slice(format_f64(buf, x).as_bytes());
}

/// Writes `trajectory.csv` row by row and hashes the 12 state columns as little-endian f64.
pub struct TrajectoryWriter {
    out: BufWriter<File>,
    sha: Sha256,
    rows: u64,
    dt: f64,
    buf: ryu::Buffer,
    int: itoa::Buffer,
    /// The row being built (≈ 900 bytes).
    line: Vec<u8>,
}

impl TrajectoryWriter {
    pub fn create(path: &Path, dt: f64) -> io::Result<Self> {
        // 64 KiB, not more: the buffer is rewritten every ≈ 70 rows, so it stays in the cache
        // (a 1 MiB one cost a cache miss per 64 bytes written on a busy machine).
        let mut out = BufWriter::with_capacity(1 << 16, File::create(path)?);
        writeln!(out, "{}", trajectory_header())?;
        Ok(Self {
            out,
            sha: Sha256::new(),
            rows: 0,
            dt,
            buf: ryu::Buffer::new(),
            int: itoa::Buffer::new(),
            line: Vec::with_capacity(1024),
        })
    }

    /// One row: UAV `uav` at step `k`. The row is built in one line buffer and written at
    /// once: one copy into the file's buffer instead of ≈ 100 small ones.
    pub fn row(&mut self, k: u64, uav: u32, s: &UavState, tel: &Telemetry, u: &Controls) -> io::Result<()> {
        let st = s.to_array();
        for x in st {
            self.sha.update(x.to_le_bytes());
        }
        let line = &mut self.line;
        let b = &mut self.buf;
        line.clear();
        line.extend_from_slice(self.int.format(k).as_bytes());
        push(line, b, k as f64 * self.dt);
        line.push(b',');
        line.extend_from_slice(self.int.format(uav).as_bytes());
        for x in st {
            push(line, b, x);
        }
        push(line, b, tel.airspeed_mps);
        push(line, b, tel.v_ref_mps);
        for x in tel.att_ref_deg {
            push(line, b, x);
        }
        for c in 0..4 {
            for x in [tel.e[c], tel.big_e[c], tel.lower[c], tel.upper[c], tel.upsilon[c]] {
                push(line, b, x);
            }
        }
        for x in tel.e_omega_dps.iter().chain(tel.omega_d_dps.iter()) {
            push(line, b, *x);
        }
        for x in [
            tel.phi_hat_v,
            tel.phi_hat_omega,
            u.thrust_n,
            u.surfaces_rad.x,
            u.surfaces_rad.y,
            u.surfaces_rad.z,
        ] {
            push(line, b, x);
        }
        line.push(b'\n');
        self.out.write_all(line)?;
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

/// Writes `triggers.csv` (`step,t,uav,channel,value`, one row per broadcast value) and counts
/// the rows per UAV and channel.
pub struct TriggerLog {
    out: BufWriter<File>,
    dt: f64,
    counts: Vec<[u64; 4]>,
    buf: ryu::Buffer,
}

impl TriggerLog {
    pub fn create(path: &Path, n: usize, dt: f64) -> io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "step,t,uav,channel,value")?;
        Ok(Self {
            out,
            dt,
            counts: vec![[0; 4]; n],
            buf: ryu::Buffer::new(),
        })
    }

    /// Logs one channel value broadcast by `uav` at `step`.
    pub fn value(&mut self, step: u64, uav: u32, channel: usize, value: f64) -> io::Result<()> {
        write!(self.out, "{step}")?;
        put(&mut self.out, &mut self.buf, step as f64 * self.dt)?;
        write!(self.out, ",{uav},{}", CHANNELS[channel])?;
        put(&mut self.out, &mut self.buf, value)?;
        self.out.write_all(b"\n")?;
        if let Some(c) = self.counts.get_mut(uav as usize - 1) {
            c[channel] += 1;
        }
        Ok(())
    }

    /// Logs every channel of a broadcast.
    pub fn broadcast(&mut self, b: &Broadcast) -> io::Result<()> {
        for c in 0..4 {
            if b.mask & (1 << c) != 0 {
                self.value(b.step, b.uav, c, b.values[c])?;
            }
        }
        Ok(())
    }

    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }

    pub fn counts(&self) -> &[[u64; 4]] {
        &self.counts
    }

    pub fn finish(mut self) -> io::Result<Vec<[u64; 4]>> {
        self.out.flush()?;
        Ok(self.counts)
    }
}
