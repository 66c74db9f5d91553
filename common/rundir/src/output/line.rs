//! One CSV row being formatted: a fixed buffer filled with fixed-size copies, shared by both
//! writers.

/// Longest row of `trajectory.csv` (the longer of the two CSVs): two integers of ≤ 20 digits
/// and 50 floats of ≤ 24 characters, each with its comma, and the newline.
const LINE_MAX: usize = 2 * 21 + 50 * 25 + 1;

/// One row being formatted: a fixed buffer and its length. Fields are copied in with
/// fixed-size moves ([`Line::push`]) instead of a `memcpy` call per field, which cost as much
/// as the digits on this path (a sample of the plant's calls: half of them were these).
pub(super) struct Line {
    bytes: Box<[u8; LINE_MAX + 32]>,
    len: usize,
}

impl Line {
    pub(super) fn new() -> Self {
        Self {
            bytes: Box::new([0; LINE_MAX + 32]),
            len: 0,
        }
    }

    /// Appends `s` (at most 32 bytes, and the row stays within [`LINE_MAX`]) with two
    /// overlapping fixed-size copies: the first and the last 2, 4, 8 or 16 bytes of `s`.
    #[inline]
    pub(super) fn push(&mut self, s: &[u8]) {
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

    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    pub(super) fn byte(&mut self, b: u8) {
        assert!(self.len < LINE_MAX, "row longer than {LINE_MAX} bytes");
        self.bytes[self.len] = b;
        self.len += 1;
    }

    pub(super) fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

/// Appends `,x` in shortest round-trip form.
#[inline]
pub(super) fn put(line: &mut Line, buf: &mut zmij::Buffer, x: f64) {
    line.byte(b',');
    line.push(buf.format(x).as_bytes());
}
