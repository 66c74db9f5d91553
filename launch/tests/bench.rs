//! `swarm bench` with a tiny configuration: it runs every mode, writes bench.json, bench.csv and
//! the plot, and rejects bad flags with exit 2 and one line. Nothing here asserts speed.
//! Needs the workspace's binaries next to `swarm` (`cargo build --release --workspace`).

use std::path::Path;

mod common;
use common::wire::real_lens;
use common::{json, scratch, summary, swarm, swarm_into, swarm_ok, swarm_ok_into, SWARM};

fn require_binaries() {
    let dir = Path::new(SWARM).parent().unwrap();
    for b in ["swarm-agent", "swarm-plant", "swarm-coordinator"] {
        assert!(
            dir.join(b).exists(),
            "{b} is missing next to {SWARM}: run `cargo build --release --workspace` first"
        );
    }
}

#[test]
fn tiny_bench_writes_every_output() {
    require_binaries();
    let d = scratch("bench", "tiny");
    let out = d.join("b");
    let o = swarm_into(&out, "bench --agents 2,3 --t-end 0.2 --repeat 1");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("least-squares fit"), "{stdout}");
    let b = json(&out.join("bench.json"));
    rows_are_against_their_floors(&b);
    assert!(stdout.contains("reference: multi-process / floor-socket"), "{stdout}");
    floors_carry_their_partners_rate(&b);
    the_fit_over_the_floor_is_the_difference(&b);
    assert!(b["machine"]["cpus"].as_u64().unwrap() >= 1);
    // The machine's wake-up probe ran at both ends: a round trip takes µs, not ns or ms.
    for when in ["switch_start", "switch_end"] {
        let us = b["machine"][when]["same_cpu_us"].as_f64().unwrap_or(f64::NAN);
        assert!((0.1..10_000.0).contains(&us), "{when}: {us} µs");
    }
    assert!(stdout.contains("wake-up round trip between two processes"), "{stdout}");
    // Multi-process rows say when their plant wrote the trajectory (`auto`: inline at N ≤ 3).
    for r in b["rows"].as_array().unwrap() {
        let want = (r["mode"] == "multi-process").then_some("inline");
        assert_eq!(r["trajectory"].as_str(), want, "{r}");
    }
    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9, "{csv}");
    assert!(csv.lines().next().unwrap().contains(",trajectory,"), "{csv}");
    assert!(
        csv.lines().next().unwrap().contains(",floor_ratio,socket_floor_ratio,"),
        "{csv}"
    );
    assert!(std::fs::read_to_string(out.join("bench-steps.svg"))
        .unwrap()
        .contains("<svg"));
    assert!(std::fs::metadata(out.join("bench-steps.png")).unwrap().len() > 1000);
    // The scratch run directories are gone.
    assert!(!out.join("scratch").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// Every mode of every N has a row, each ratio is to the floor of its own N.
fn rows_are_against_their_floors(b: &serde_json::Value) {
    let rows = b["rows"].as_array().unwrap();
    // in-process, floor, multi-process and the stock-iceoryx2 floor for each N.
    assert_eq!(rows.len(), 8, "{rows:?}");
    let us_of = |mode: &str, n: u64| {
        rows.iter().find(|r| r["mode"] == mode && r["agents"] == n).unwrap()["us_per_step"]
            .as_f64()
            .unwrap()
    };
    for r in rows {
        assert!(r["us_per_step"].as_f64().unwrap() > 0.0, "{r}");
        assert_eq!(r["failed"], 0);
        let n = r["agents"].as_u64().unwrap();
        let ratio = |key: &str, floor: &str| {
            let (got, want) = (
                r[key].as_f64().unwrap(),
                us_of(r["mode"].as_str().unwrap(), n) / us_of(floor, n),
            );
            assert!((got - want).abs() <= 1e-9 * want, "{key} of {r}: {got} vs {want}");
        };
        match r["mode"].as_str().unwrap() {
            "multi-process" => {
                ratio("floor_ratio", "floor");
                ratio("socket_floor_ratio", "floor-socket");
                assert!(r["agent_rss_max_kib"].as_f64().unwrap() > 0.0, "{r}");
            }
            // How much slower the stock service makes the same loop.
            "floor-socket" => ratio("floor_ratio", "floor"),
            _ => assert!(r["socket_floor_ratio"].is_null(), "{r}"),
        }
    }
}

/// The floor carried the broadcast rate its multi-process partner really had.
fn floors_carry_their_partners_rate(b: &serde_json::Value) {
    let ms = b["measurements"].as_array().unwrap();
    for n in [2u64, 3] {
        let of = |mode: &str| {
            ms.iter()
                .find(|m| m["mode"] == mode && m["agents"] == n)
                .unwrap_or_else(|| panic!("no {mode} at N = {n}"))["samples"][0]
                .clone()
        };
        let (mp, fl, so) = (of("multi-process"), of("floor"), of("floor-socket"));
        let samples = mp["broadcast_samples"].as_u64().unwrap();
        assert!(samples > 0, "DSTCM broadcasts at t = 0: {mp}");
        let steps = mp["steps"].as_u64().unwrap();
        let every = ((n * (steps + 1)) as f64 / samples as f64).round().max(1.0) as u64;
        assert_eq!(fl["broadcast_every"].as_u64(), Some(every), "{fl}");
        assert_eq!(so["broadcast_every"].as_u64(), Some(every), "{so}");
    }
}

/// What the multi-process run adds to the floor, fitted over the same N: least squares is
/// linear, so its line is the difference of the two modes' lines.
fn the_fit_over_the_floor_is_the_difference(b: &serde_json::Value) {
    assert_eq!(b["fits"].as_array().unwrap().len(), 4);
    let fit = |m: &str| b["fits"].as_array().unwrap().iter().find(|f| f["mode"] == m).unwrap()["fit"].clone();
    let (mp, fl, over) = (fit("multi-process"), fit("floor"), b["over_floor"]["fit"].clone());
    for k in ["a", "b"] {
        let (o, d) = (
            over[k].as_f64().unwrap(),
            mp[k].as_f64().unwrap() - fl[k].as_f64().unwrap(),
        );
        assert!((o - d).abs() <= 1e-9 * (1.0 + d.abs()), "{k}: {o} vs {d}");
    }
}

/// One run per policy of N = 2 for 0.05 s, multi-process and floor only, with `extra` flags;
/// asserts success and returns the scratch directory, the output and bench.json.
fn tiny_sweep(tag: &str, extra: &[&str]) -> (std::path::PathBuf, std::process::Output, serde_json::Value) {
    let d = scratch("bench", tag);
    let out = d.join("b");
    let mut args = vec![
        "bench",
        "--agents",
        "2",
        "--t-end",
        "0.05",
        "--modes",
        "multi-process,floor",
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap(), "--repeat", "1"]);
    let o = swarm_ok(&args);
    let b = json(&out.join("bench.json"));
    (d, o, b)
}

#[test]
fn policy_sweep_measures_every_combination() {
    require_binaries();
    let (d, o, b) = tiny_sweep("sweep", &["--policy-sweep"]);
    let rows = b["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 12, "6 policies × 2 modes: {rows:?}");
    assert_eq!(rows.iter().filter(|r| r["main"] == true).count(), 2);
    assert_eq!(b["best"].as_array().unwrap().len(), 1);
    assert!(String::from_utf8_lossy(&o.stdout).contains("policy sweep"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn spin_sweep_measures_each_budget_against_its_own_floor() {
    require_binaries();
    let (d, o, b) = tiny_sweep(
        "spin",
        &["--placement", "spread", "--spin-us", "7", "--spin-sweep", "20,40"],
    );
    let rows = b["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6, "3 budgets × 2 modes: {rows:?}");
    for us in [7, 20, 40] {
        let of = |mode: &str| {
            rows.iter()
                .find(|r| r["mode"] == mode && r["spin_us"] == us)
                .unwrap_or_else(|| panic!("no {mode} row at {us} µs: {rows:?}"))
        };
        let (multi, floor) = (of("multi-process"), of("floor"));
        assert_eq!(multi["main"], us == 7, "{multi:?}");
        assert_eq!(multi["placement"], "spread");
        let ratio = multi["floor_ratio"].as_f64().unwrap();
        let want = multi["us_per_step"].as_f64().unwrap() / floor["us_per_step"].as_f64().unwrap();
        assert!(
            (ratio - want).abs() < 1e-9,
            "{us} µs: ratio {ratio} is not to its own floor ({want})"
        );
    }
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("spread+spin40us"), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn grouped_agents_are_measured_against_a_grouped_floor() {
    require_binaries();
    // N = 3 with 2 per process: two agent processes in the run and in its floor; N = 2 hosts
    // both in one.
    let d = scratch("bench", "grouped");
    let out = d.join("b");
    let o = swarm_ok_into(
        &out,
        "bench --agents 2,3 --agents-per-process 2 --t-end 0.05 --modes multi-process,floor --repeat 1",
    );
    let b = json(&out.join("bench.json"));
    assert_eq!(b["agents_per_process"], 2);
    let ms = b["measurements"].as_array().unwrap();
    assert_eq!(ms.len(), 4, "{ms:?}");
    for m in ms {
        assert_eq!(m["agents_per_process"], 2, "{m}");
        if m["mode"] == "multi-process" {
            let procs = m["samples"][0]["procs"]["agent_processes"].as_u64();
            let want = m["agents"].as_u64().map(|n| n.div_ceil(2));
            assert_eq!(procs, want, "{m}");
        }
    }
    let csv = std::fs::read_to_string(out.join("bench.csv")).unwrap();
    assert!(csv.starts_with("mode,agents,agents_per_process,"), "{csv}");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("host up to 2 agents per agent process"), "{text}");
    assert!(text.contains("N = 3, per step, 2 agents per process"), "{text}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_floor_starts_the_processes_of_the_real_run_and_sends_samples_of_its_sizes() {
    require_binaries();
    let d = scratch("bench", "same-shape");
    let out = d.join("run");
    // 7 UAVs, 3 per process: agent processes of 3, 3 and 1.
    swarm_ok_into(&out, "run --quiet --agents 7 --agents-per-process 3 --t-end 0.05");
    let s = summary(&out);
    let names = |v: &serde_json::Value, key: &str| -> Vec<String> {
        v[key]
            .as_array()
            .unwrap_or_else(|| panic!("no {key} in {v}"))
            .iter()
            .map(|p| p.get("name").unwrap_or(p).as_str().unwrap().to_string())
            .collect()
    };
    let real = names(&s, "processes");
    let o = swarm_ok(&[
        "bench",
        "--floor-run",
        "--agents",
        "7",
        "--agents-per-process",
        "3",
        "--steps",
        "20",
        "--warmup",
        "0",
        "--broadcast-every",
        "2",
    ]);
    let line = String::from_utf8_lossy(&o.stdout);
    let f: serde_json::Value = serde_json::from_str(line.lines().last().unwrap()).unwrap();
    assert_eq!(real, names(&f, "processes"), "{f}");
    assert_eq!(real.len(), 2 + 3, "{real:?}");
    // The samples of the floor are as long as the real ones (a run tag's varint takes 1–10
    // bytes; nothing else in them varies in length).
    let (lo, hi) = (real_lens(0, 7), real_lens(u64::MAX, 7));
    for (i, key) in ["control_bytes", "broadcast_bytes", "states_bytes"].iter().enumerate() {
        let got = f[key].as_u64().unwrap() as usize;
        assert!(
            (lo[i]..=hi[i]).contains(&got),
            "{key}: {got} not in {}..={}",
            lo[i],
            hi[i]
        );
        assert_eq!(hi[i] - lo[i], 9, "{key}: only the tag varies");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_flags_exit_2_with_one_line() {
    let d = scratch("bench", "bad");
    let out = d.join("b");
    let out = out.to_str().unwrap();
    for args in [
        vec!["bench", "--agents", "0", "--out", out],
        vec!["bench", "--agents", "3", "--t-end", "-1", "--out", out],
        vec!["bench", "--agents", "3", "--repeat", "0", "--out", out],
        vec!["bench", "--agents", "3", "--agents-per-process", "0", "--out", out],
        vec!["bench", "--agents", "3", "--topology", "edges", "--out", out],
        vec!["bench", "--agents", "3", "--timeout", "0", "--out", out],
        vec!["bench", "--agents", "3", "--spin-sweep", "0", "--out", out],
        vec![
            "bench",
            "--agents",
            "3",
            "--wait",
            "block",
            "--spin-us",
            "40",
            "--out",
            out,
        ],
    ] {
        let o = swarm(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
    }
    // Nothing was created for a rejected invocation.
    assert!(!Path::new(out).exists());
    let _ = std::fs::remove_dir_all(&d);
}
