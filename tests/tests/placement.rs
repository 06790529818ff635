//! Placement of the stages on the cores: `[integrator]`, `[planner]` and `[grasper] cpu` pin
//! each process, as the kernel reports its affinity while the episode runs.

use pcag_tests::Launch;
use std::time::Duration;

/// The CPUs the kernel lets process `pid` run on (`Cpus_allowed_list`, e.g. "0" or "0-1").
fn allowed_cpus(pid: i32) -> String {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("process status");
    status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .expect("Cpus_allowed_list")
        .trim()
        .to_string()
}

/// The CPUs of a kernel CPU list ("0-2,5").
fn cpu_list(list: &str) -> Vec<usize> {
    list.split(',')
        .flat_map(|part| {
            let (a, b) = part.split_once('-').unwrap_or((part, part));
            let (a, b): (usize, usize) = (a.parse().expect("cpu"), b.parse().expect("cpu"));
            a..=b
        })
        .collect()
}

#[test]
fn each_stage_runs_on_the_cpu_its_configuration_names() {
    // The CPUs this test may use: the first for the integrator, the last for the planner and
    // the grasper (with one CPU, the same for all).
    let mine = cpu_list(&allowed_cpus(std::process::id() as i32));
    let (first, last) = (mine[0], *mine.last().expect("at least one CPU"));
    let config = format!(
        "[controller]\nmax_views = 6\n[grasper]\nmax_opening_m = 0.01\ncpu = {last}\n\
         [planner]\ncpu = {last}\n[integrator]\ncpu = {first}\n"
    );
    let mut run = Launch::start(&["demo", "--seed", "2", "--progress", "views"], &config);
    let line = run.wait_for_line(Duration::from_secs(120), |l| l.contains("views=  2"));
    assert!(line.is_some(), "no progress: {}", run.stdout.join("\n"));
    for (stage, cpu) in [("integrator", first), ("planner", last), ("grasper", last)] {
        assert_eq!(
            cpu_list(&allowed_cpus(run.stage_pid(stage))),
            [cpu],
            "{stage}"
        );
    }
    // A stage without the option keeps every CPU.
    assert_eq!(cpu_list(&allowed_cpus(run.stage_pid("controller"))), mine);
    assert!(run.finish(Duration::from_secs(300)).success());
}
