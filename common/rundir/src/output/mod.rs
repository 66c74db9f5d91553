//! Run outputs: `trajectory.csv` (with its SHA-256), `triggers.csv` and `summary.json`.
//! Floats are written in shortest round-trip form, so parsing the CSV gives the exact bits.

mod summary;

pub use summary::{
    Channels, Divergence, DivergenceChannel, FaultKind, FaultRecord, Messages, Mode, ProcessUsage, RunPolicy, Status,
    Summary, Timing, UavSummary,
};

use sha2::{Digest, Sha256};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use dstc_core::control::{Broadcast, Telemetry};
use dstc_core::model::{Controls, UavState};
use dstc_core::CHANNELS;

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

/// Longest row of `trajectory.csv` (the longer of the two CSVs): two integers of ≤ 20 digits
/// and 50 floats of ≤ 24 characters, each with its comma, and the newline.
const LINE_MAX: usize = 2 * 21 + 50 * 25 + 1;

/// One row being formatted: a fixed buffer and its length. Fields are copied in with
/// fixed-size moves ([`Line::push`]) instead of a `memcpy` call per field, which cost as much
/// as the digits on this path (a sample of the plant's calls: half of them were these).
struct Line {
    bytes: Box<[u8; LINE_MAX + 32]>,
    len: usize,
}

impl Line {
    fn new() -> Self {
        Self {
            bytes: Box::new([0; LINE_MAX + 32]),
            len: 0,
        }
    }

    /// Appends `s` (at most 32 bytes, and the row stays within [`LINE_MAX`]) with two
    /// overlapping fixed-size copies: the first and the last 2, 4, 8 or 16 bytes of `s`.
    #[inline]
    fn push(&mut self, s: &[u8]) {
        let (n, at) = (s.len(), self.len);
        assert!(n <= 32 && at + n <= LINE_MAX, "row field of {n} bytes at {at}");
        let d = &mut self.bytes[at..at + 32];
        match n {
            0 => {}
            1 => d[0] = s[0],
            2..=3 => {
                d[..2].copy_from_slice(&s[..2]);
                d[n - 2..n].copy_from_slice(&s[n - 2..]);
            }
            4..=7 => {
                d[..4].copy_from_slice(&s[..4]);
                d[n - 4..n].copy_from_slice(&s[n - 4..]);
            }
            8..=15 => {
                d[..8].copy_from_slice(&s[..8]);
                d[n - 8..n].copy_from_slice(&s[n - 8..]);
            }
            _ => {
                d[..16].copy_from_slice(&s[..16]);
                d[n - 16..n].copy_from_slice(&s[n - 16..]);
            }
        }
        self.len += n;
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    fn byte(&mut self, b: u8) {
        assert!(self.len < LINE_MAX, "row longer than {LINE_MAX} bytes");
        self.bytes[self.len] = b;
        self.len += 1;
    }

    fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

/// Appends `,x` in shortest round-trip form.
#[inline]
fn put(line: &mut Line, buf: &mut zmij::Buffer, x: f64) {
    line.byte(b',');
    line.push(buf.format(x).as_bytes());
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

/// Spools `trajectory.csv`'s rows as raw bits and writes the CSV from them at the end.
///
/// A row costs ≈ 1.4 µs to format in a warm loop and 2–3 µs on a machine whose cores are
/// saturated by a swarm's processes, where it competes with the agents for the CPUs: the plant
/// of a multi-process run therefore only copies each row's [`RowFields`] (404 bytes, little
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

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Writes `triggers.csv` (`step,t,uav,channel,value`, one row per broadcast value) and counts
/// the rows per UAV and channel.
pub struct TriggerLog {
    out: BufWriter<File>,
    dt: f64,
    counts: Vec<[u64; 4]>,
    buf: zmij::Buffer,
    ints: itoa::Buffer,
    line: Line,
}

impl TriggerLog {
    pub fn create(path: &Path, n: usize, dt: f64) -> io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "step,t,uav,channel,value")?;
        Ok(Self {
            out,
            dt,
            counts: vec![[0; 4]; n],
            buf: zmij::Buffer::new(),
            ints: itoa::Buffer::new(),
            line: Line::new(),
        })
    }

    /// Logs one channel value broadcast by `uav` at `step`.
    pub fn value(&mut self, step: u64, uav: u32, channel: usize, value: f64) -> io::Result<()> {
        let (line, b) = (&mut self.line, &mut self.buf);
        line.clear();
        line.push(self.ints.format(step).as_bytes());
        put(line, b, step as f64 * self.dt);
        line.byte(b',');
        line.push(self.ints.format(uav).as_bytes());
        line.byte(b',');
        line.push(CHANNELS[channel].as_bytes());
        put(line, b, value);
        line.byte(b'\n');
        self.out.write_all(line.as_bytes())?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh scratch directory (removed by the test).
    fn scratch(tag: &str) -> std::path::PathBuf {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let d = std::env::temp_dir().join(format!("dstc-output-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Row `i`: every column different, with the awkward floats (−0, subnormal, huge,
    /// non-finite) somewhere.
    fn row(i: u64) -> (UavState, Telemetry, Controls) {
        let odd = [
            -0.0,
            5e-324,
            1.7976931348623157e308,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut v = (0..ROW_FIELDS).map(|j| (i as f64 + 1.0) * (j as f64 - 20.5) / 3.0);
        let mut a = [0.0; 12];
        a.iter_mut().for_each(|x| *x = v.next().unwrap());
        let mut tel = Telemetry {
            airspeed_mps: v.next().unwrap(),
            v_ref_mps: v.next().unwrap(),
            ..Telemetry::default()
        };
        tel.att_ref_deg.iter_mut().for_each(|x| *x = v.next().unwrap());
        tel.e = [odd[i as usize % odd.len()], 1.0 / 3.0, -2.5e-7, 12.0];
        tel.upper = [f64::INFINITY, 1.0, 2.0, 3.0];
        let u = Controls::default();
        (UavState::from_array(&a), tel, u)
    }

    #[test]
    fn spooled_rows_give_the_bytes_and_hash_of_direct_rows() {
        let d = scratch("spool");
        let (direct, spooled) = (d.join("direct.csv"), d.join("spooled.csv"));
        let mut w = TrajectoryWriter::create(&direct, 0.005).unwrap();
        let mut sp = TrajectorySpool::create(&spooled, 0.005).unwrap();
        for i in 0..300 {
            let (s, tel, u) = row(i);
            w.row(i / 3, (i % 3) as u32 + 1, &s, &tel, &u).unwrap();
            sp.row(i / 3, (i % 3) as u32 + 1, &s, &tel, &u).unwrap();
        }
        assert_eq!(sp.rows(), 300);
        let (a, b) = (w.finish().unwrap(), sp.finish().unwrap());
        assert_eq!(a, b, "state hash");
        let (a_csv, b_csv) = (std::fs::read(&direct).unwrap(), std::fs::read(&spooled).unwrap());
        assert_eq!(a_csv.iter().filter(|&&c| c == b'\n').count(), 301);
        assert!(a_csv == b_csv, "spooled CSV differs from the direct one");
        assert!(!spooled.with_extension("spool").exists(), "spool left behind");
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// Every length a field can have lands whole, after what came before.
    #[test]
    fn line_push_copies_every_length_exactly() {
        let src: Vec<u8> = (0..32u8).map(|i| b'a' + i % 26).collect();
        let mut line = super::Line::new();
        let mut want = Vec::new();
        for n in 0..=32 {
            line.push(&src[..n]);
            line.byte(b'|');
            want.extend_from_slice(&src[..n]);
            want.push(b'|');
        }
        assert_eq!(line.as_bytes(), &want[..]);
    }

    #[test]
    fn every_field_parses_back_to_its_bits() {
        let d = scratch("bits");
        let csv = d.join("trajectory.csv");
        let mut w = TrajectoryWriter::create(&csv, 0.005).unwrap();
        let rows: Vec<RowFields> = (0..12)
            .map(|i| {
                let (s, tel, u) = row(i);
                row_fields(&s, &tel, &u)
            })
            .collect();
        for (i, f) in rows.iter().enumerate() {
            w.fields(i as u64, 7, f).unwrap();
        }
        w.finish().unwrap();
        let text = std::fs::read_to_string(&csv).unwrap();
        for (i, (line, f)) in text.lines().skip(1).zip(&rows).enumerate() {
            let cols: Vec<&str> = line.split(',').collect();
            assert_eq!(cols.len(), 3 + ROW_FIELDS, "row {i}");
            assert_eq!((cols[0], cols[2]), (i.to_string().as_str(), "7"));
            assert_eq!(cols[1].parse::<f64>().unwrap().to_bits(), (i as f64 * 0.005).to_bits());
            for (j, (c, x)) in cols[3..].iter().zip(f).enumerate() {
                let y: f64 = c.parse().unwrap_or_else(|e| panic!("row {i} field {j} {c:?}: {e}"));
                assert!(
                    y.to_bits() == x.to_bits() || (y.is_nan() && x.is_nan()),
                    "row {i} field {j}: {c} for {x:e}"
                );
            }
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_dropped_spool_still_writes_its_rows() {
        let d = scratch("drop");
        let csv = d.join("trajectory.csv");
        {
            let mut sp = TrajectorySpool::create(&csv, 0.005).unwrap();
            for i in 0..4 {
                let (s, tel, u) = row(i);
                sp.row(i, 1, &s, &tel, &u).unwrap();
            }
            assert!(csv.with_extension("spool").exists());
            assert!(!csv.exists(), "the CSV is written at the end, not row by row");
        }
        let text = std::fs::read_to_string(&csv).unwrap();
        assert_eq!(text.lines().count(), 5, "header and 4 rows");
        assert!(text.lines().nth(4).unwrap().starts_with("3,0.015,1,"));
        assert!(!csv.with_extension("spool").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
