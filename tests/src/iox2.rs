//! What iceoryx2 leaves on the machine: files a process has open, entries named after pids,
//! service records of a run.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// Every iceoryx2 file (`iox2` in the path: shared memory in `/dev/shm`, sockets and tags under
/// the iceoryx2 temp directory) a process has open or mapped.
pub fn iox2_files_of(pid: i32) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    if let Ok(maps) = fs::read_to_string(format!("/proc/{pid}/maps")) {
        for line in maps.lines() {
            if let Some(i) = line.find('/') {
                let p = line[i..].trim_end_matches(" (deleted)");
                if p.contains("iox2") {
                    out.insert(PathBuf::from(p));
                }
            }
        }
    }
    if let Ok(rd) = fs::read_dir(format!("/proc/{pid}/fd")) {
        for e in rd.flatten() {
            if let Ok(target) = fs::read_link(e.path()) {
                if target.to_string_lossy().contains("iox2") && target.is_absolute() {
                    out.insert(target);
                }
            }
        }
    }
    out
}

/// Every `/dev/shm` entry whose name contains `needle`.
pub fn shm_entries_containing(needle: &str) -> Vec<String> {
    fs::read_dir("/dev/shm")
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().to_str().map(str::to_string))
                .filter(|n| n.contains(needle))
                .collect()
        })
        .unwrap_or_default()
}

/// The iceoryx2 directories the tests inspect: `/dev/shm` (shared memory) and the iceoryx2
/// roots that hold node and service records: `/dev/shm/iceoryx2`, where the project keeps
/// them, and iceoryx2's default under the temp directory.
pub fn iox2_roots() -> Vec<PathBuf> {
    let mut v = vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from("/dev/shm/iceoryx2"),
        PathBuf::from("/tmp/iceoryx2"),
    ];
    let t = std::env::temp_dir().join("iceoryx2");
    if !v.contains(&t) {
        v.push(t);
    }
    v
}

/// The pids encoded in an iceoryx2 file name. iceoryx2 names its shared memory, sockets and
/// node records after `UniqueSystemId`s (decimal u128: seconds | nanoseconds << 32 | pid << 64 |
/// counter << 96) of the process that created them, so every resource can be traced to its
/// creator's pid.
pub fn iox2_pids_in_name(name: &str) -> Vec<u32> {
    name.split(|c: char| !c.is_ascii_digit())
        .filter(|d| d.len() >= 20)
        .filter_map(|d| d.parse::<u128>().ok())
        .filter(|v| *v >= 1u128 << 64)
        .map(|v| ((v >> 64) & 0xffff_ffff) as u32)
        .collect()
}

/// Every entry under the iceoryx2 directories ([`iox2_roots`]: `/dev/shm`, and the record
/// roots to three levels) created by one of `pids`, by the pid in its name (see
/// [`iox2_pids_in_name`]).
pub fn iox2_entries_of_pids(pids: &BTreeSet<u32>) -> Vec<PathBuf> {
    fn walk(dir: &Path, depth: usize, pids: &BTreeSet<u32>, out: &mut Vec<PathBuf>) {
        let Ok(rd) = fs::read_dir(dir) else { return };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let path = e.path();
            let iox = name.contains("iox2") || dir.to_string_lossy().contains("iceoryx2");
            if iox && iox2_pids_in_name(&name).iter().any(|p| pids.contains(p)) {
                out.push(path.clone());
            }
            if depth > 0 && e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                walk(&path, depth - 1, pids, out);
            }
        }
    }
    let mut out = Vec::new();
    for root in iox2_roots() {
        let depth = if root == Path::new("/dev/shm") { 0 } else { 3 };
        walk(&root, depth, pids, &mut out);
    }
    out.sort();
    out.dedup();
    out
}

/// iceoryx2's service records (`<root>/services/*.service`, one per service, holding its name)
/// that name a service of run `run_id` — e.g. one whose creator died half-way (its record then
/// stays writable and is never removed). Records carry no pid, so they are found by content.
pub fn iox2_service_records_of_run(run_id: &str) -> Vec<PathBuf> {
    let needle = format!("\"{run_id}/");
    let mut out: Vec<PathBuf> = iox2_roots()
        .iter()
        .filter_map(|r| fs::read_dir(r.join("services")).ok())
        .flat_map(|rd| rd.flatten().map(|e| e.path()))
        .filter(|p| fs::read(p).is_ok_and(|b| b.windows(needle.len()).any(|w| w == needle.as_bytes())))
        .collect();
    out.sort();
    out.dedup();
    out
}
