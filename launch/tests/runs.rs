//! `swarm list` and `swarm logs` over real run directories: a multi-process run with an agent
//! killed, an in-process run, and the directories that are not runs.

use std::path::Path;

mod common;
use common::{scratch, summary, swarm, swarm_ok, swarm_ok_into};

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Exit 2 and one line on stderr naming `needle`.
fn refused(o: &std::process::Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line, got {err:?}");
    assert!(
        err.starts_with("error: ") && err.contains(needle),
        "{err:?} should name {needle}"
    );
}

#[test]
fn list_and_logs_read_real_runs() {
    let d = scratch("runs", "list");
    let runs = d.join("runs");
    let (kill, inproc) = (runs.join("kill"), runs.join("inproc"));
    swarm_ok_into(&kill, "run --agents 3 --t-end 2 --kill 2@1 --quiet");
    swarm_ok_into(&inproc, "run --in-process --t-end 1 --quiet");
    // Not runs: an unrelated folder and a staging directory; a broken summary is named.
    std::fs::create_dir_all(runs.join("notes")).unwrap();
    std::fs::create_dir_all(runs.join(".staging-x")).unwrap();
    std::fs::create_dir_all(runs.join("broken")).unwrap();
    std::fs::write(runs.join("broken/summary.json"), "{").unwrap();

    list_names_each_run(&runs, &kill, &inproc);

    logs_merge_the_processes_in_time_order(&kill);
    // One agent's last line, selected by id.
    let text = stdout(&swarm_ok(&["logs", kill.to_str().unwrap(), "2", "--tail", "1"]));
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(text.starts_with("agent-2 | "), "{text}");

    refused(&swarm(&["logs", inproc.to_str().unwrap()]), "no logs/");
    std::fs::create_dir_all(runs.join("notes/logs")).unwrap();
    refused(&swarm(&["logs", runs.join("notes").to_str().unwrap()]), "no .log files");
    refused(&swarm(&["logs", kill.to_str().unwrap(), "9"]), "\"9\"");
    refused(&swarm(&["logs", d.join("nowhere").to_str().unwrap()]), "nowhere");
    refused(&swarm(&["list", d.join("nowhere").to_str().unwrap()]), "nowhere");
    let _ = std::fs::remove_dir_all(&d);
}

/// `swarm list` names every run with its mode, status and counts, and a broken summary.
fn list_names_each_run(runs: &Path, kill: &Path, inproc: &Path) {
    let text = stdout(&swarm_ok(&["list", runs.to_str().unwrap()]));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "header and three entries:\n{text}");
    assert!(
        lines[0].starts_with("run ") && lines[0].contains("broadcasts"),
        "{text}"
    );
    let row = |name: &str| -> Vec<&str> {
        let l = lines
            .iter()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no row for {name}:\n{text}"));
        l.split_whitespace().collect()
    };
    let s = summary(kill);
    let k = row("kill");
    assert_eq!(&k[1..6], ["run", "multi-process", "completed", "dstcm", "3"], "{text}");
    assert_eq!(k[7], s["messages"]["broadcasts_sent"].to_string(), "{text}");
    assert_eq!(k[9], "1", "one fault: {text}");
    let i = row("inproc");
    assert_eq!(&i[1..4], ["run", "in-process", "completed"], "{text}");
    assert_eq!(
        i[7],
        summary(inproc)["messages"]["broadcasts_sent"].to_string(),
        "{text}"
    );
    assert!(row("broken").join(" ").contains("unreadable"), "{text}");
}

/// Warnings of every process, merged in time order: the plant's detection is among them.
fn logs_merge_the_processes_in_time_order(kill: &Path) {
    let text = stdout(&swarm_ok(&["logs", kill.to_str().unwrap(), "--level", "warn"]));
    assert!(
        text.lines()
            .any(|l| l.starts_with("plant ") && l.contains("agent dead")),
        "{text}"
    );
    let mut last = String::new();
    for l in text.lines() {
        let (process, line) = l.split_once(" | ").unwrap_or_else(|| panic!("no prefix: {l}"));
        assert!(
            ["coordinator", "plant", "agent-1", "agent-2", "agent-3"].contains(&process.trim()),
            "{l}"
        );
        assert!(!line.contains(" INFO "), "{l}");
        let t = line.split_whitespace().next().unwrap().to_string();
        assert!(t >= last, "out of time order: {l}");
        last = t;
    }
}
