//! The census of a run's children, shared by the process tests: who ran, how many at once,
//! which iceoryx2 files they held.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use swarm_tests::*;

/// Everything seen of a run's children while it ran.
#[derive(Default)]
pub struct Census {
    /// Every child ever seen, by (pid, start time).
    pub seen: BTreeMap<(i32, u64), ProcStat>,
    /// Per role (comm), the largest number seen alive at one instant.
    pub max_per_role: BTreeMap<String, usize>,
    /// Whether one snapshot held exactly the expected set.
    pub full_snapshot: bool,
    /// `--run-id` of every child.
    pub run_ids: BTreeSet<String>,
    /// `--spin-us` of every child.
    pub spin_us: BTreeSet<String>,
    /// iceoryx2 files the children had open or mapped.
    pub iox2_files: BTreeSet<PathBuf>,
    /// The most iceoryx2 entries attributable to the run's pids seen at once.
    pub max_owned_iox2: usize,
    pub snapshots: usize,
}

impl Census {
    /// Takes one snapshot of the children of `pid`. A child whose comm is still `swarm` has been
    /// forked but not yet exec'd; it is recorded but not counted in the snapshot.
    pub fn snapshot(&mut self, pid: i32, expect: &BTreeMap<String, usize>) {
        let kids = children_of(pid);
        let mut per_role: BTreeMap<String, usize> = BTreeMap::new();
        for k in &kids {
            // The latest comm wins, so a child seen before its exec ends up under its role.
            self.seen.insert((k.pid, k.starttime), k.clone());
            if k.comm == "swarm" {
                continue;
            }
            *per_role.entry(k.comm.clone()).or_insert(0) += 1;
            self.run_ids.extend(run_id_of(k.pid));
            self.spin_us.extend(flag_of(k.pid, "--spin-us"));
            self.iox2_files.extend(iox2_files_of(k.pid));
        }
        for (role, n) in &per_role {
            let m = self.max_per_role.entry(role.clone()).or_insert(0);
            *m = (*m).max(*n);
        }
        if &per_role == expect {
            self.full_snapshot = true;
        }
        if self.snapshots % 10 == 5 {
            let owned = iox2_entries_of_pids(&self.pids(pid)).len();
            self.max_owned_iox2 = self.max_owned_iox2.max(owned);
        }
        self.snapshots += 1;
    }

    /// Asserts that nothing the `what` (launched by `launcher`) created in iceoryx2's
    /// directories exists any more: no entry named after one of its pids, and no service record
    /// of its run ids. Service records carry no pid: a service whose creator was killed half-way
    /// (a signal before iceoryx2's handler was installed) left its record behind, found by its
    /// name.
    pub fn assert_nothing_left_in_iceoryx2(&self, launcher: i32, what: &str, ctx: &str) {
        let leaked = iox2_entries_of_pids(&self.pids(launcher));
        assert!(
            leaked.is_empty(),
            "{} iceoryx2 entries created by the {what}'s processes (up to {} seen while it ran) still exist: {:?}{ctx}",
            leaked.len(),
            self.max_owned_iox2,
            &leaked[..leaked.len().min(10)]
        );
        for run_id in &self.run_ids {
            let records = iox2_service_records_of_run(run_id);
            assert!(
                records.is_empty(),
                "{} iceoryx2 service records of the {what} {run_id} still exist: {:?}{ctx}",
                records.len(),
                &records[..records.len().min(10)]
            );
        }
    }

    /// The launcher and every child seen so far.
    pub fn pids(&self, launcher: i32) -> BTreeSet<u32> {
        self.seen
            .keys()
            .map(|(p, _)| *p as u32)
            .chain([launcher as u32])
            .collect()
    }
}

/// Waits up to `grace` for every process in `procs` to stop running; returns those that still run.
pub fn wait_gone(procs: &[ProcStat], grace: Duration) -> Vec<ProcStat> {
    let end = Instant::now() + grace;
    loop {
        let alive: Vec<ProcStat> = procs.iter().filter(|p| still_running(p)).cloned().collect();
        if alive.is_empty() || Instant::now() >= end {
            return alive;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn expected_roles(agents: usize) -> BTreeMap<String, usize> {
    BTreeMap::from([
        ("swarm-agent".to_string(), agents),
        ("swarm-plant".to_string(), 1),
        ("swarm-coordinat".to_string(), 1),
    ])
}
