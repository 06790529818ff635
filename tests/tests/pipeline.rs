//! End-to-end tests of the five-process pipeline: every stream carries messages, episodes end,
//! lockstep is deterministic, killed stages are restarted, malformed frames are rejected and
//! counted, and no shared memory is left behind.

use pcag_tests::{small_config, Launch};
use std::time::Duration;

const EPISODE_TIMEOUT: Duration = Duration::from_secs(300);

#[test]
fn episodes_carry_messages_on_every_stream_and_leave_no_shared_memory() {
    let mut run = Launch::start(
        &["episodes", "--seeds", "1,2", "--quiet"],
        &small_config(6, ""),
    );
    let status = run.finish(EPISODE_TIMEOUT);
    assert!(status.success(), "pcag episodes failed: {status}");
    let results = run.json("results.json");
    let results = results.as_array().expect("results.json is an array");
    assert_eq!(results.len(), 2);
    for (r, seed) in results.iter().zip([1, 2]) {
        assert_eq!(r["seed"], seed);
        assert_eq!(r["outcome"], "aborted", "no grasp is executed yet: {r}");
        assert_eq!(r["reason"], "max_views");
        assert_eq!(r["views"], 6);
        assert!(r["frames"].as_u64().unwrap() >= 6);
        assert!(r["control_steps"].as_u64().unwrap() > 100);
        assert!(r["distance_m"].as_f64().unwrap() > 0.0, "the camera moved");
        let objects = r["scene"]["objects"].as_array().unwrap();
        let target = r["scene"]["target_index"].as_u64().unwrap() as usize;
        assert_eq!(objects[target]["is_target"], true);
    }
    let runinfo = run.json("run.json");
    for (name, s) in runinfo["streams"].as_object().unwrap() {
        let spec = wire::services::ALL_STREAMS
            .iter()
            .find(|spec| spec.name == name)
            .unwrap_or_else(|| panic!("{name} is not a stream"));
        if spec.recovery_only {
            // Used only when a stage restarts; the kill tests check them.
            assert_eq!(
                s["sent"], 0,
                "{name} carried a message without a fault: {s}"
            );
            continue;
        }
        assert!(
            s["sent"].as_u64().unwrap() > 0,
            "{name} carried no message: {s}"
        );
        assert!(
            s["received"].as_u64().unwrap() > 0,
            "{name}: nothing received: {s}"
        );
    }
    assert_eq!(runinfo["restarts"].as_array().unwrap().len(), 0);
    for s in runinfo["stopped"].as_array().unwrap() {
        assert_eq!(
            s["exit"], "exit code 0",
            "stage did not end cleanly on SIGTERM: {s}"
        );
        assert_eq!(s["killed"], false);
    }
    assert_eq!(runinfo["nodes_alive_after_stop"], 0);
    assert_eq!(
        runinfo["leftover_shm_files"].as_array().unwrap().len(),
        0,
        "{runinfo}"
    );
    assert!(runtime::ipc::leftover_files(&run.prefix).is_empty());
    // The run's report: the Markdown with the outcome table, and every plot it links to.
    let report = std::fs::read_to_string(run.out.path().join("report.md")).unwrap();
    assert!(report.contains("| episodes | SR | FR | AR |"), "{report}");
    for png in [
        "outcomes.png",
        "latency.png",
        "timeline-1.png",
        "path-1.png",
        "timeline-2.png",
        "path-2.png",
    ] {
        assert!(report.contains(png), "report.md does not show {png}");
        let bytes = std::fs::read(run.out.path().join(png)).unwrap();
        assert!(
            bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{png} is not a drawn PNG ({} bytes)",
            bytes.len()
        );
    }
    // Each episode's plans as the launcher saw them, for the plots.
    let trace = run.json("trace-1.json");
    assert_eq!(trace["seed"], 1);
    assert!(trace["views"].as_array().unwrap().len() >= 6, "{trace}");
}

#[test]
fn two_multi_episode_lockstep_runs_write_byte_identical_results() {
    let config = small_config(5, "");
    let files = ["result-3.json", "result-4.json", "results.json"];
    let mut texts: Vec<Vec<Vec<u8>>> = Vec::new();
    for _ in 0..2 {
        let mut run = Launch::start(&["episodes", "--seeds", "3,4", "--quiet"], &config);
        assert!(run.finish(EPISODE_TIMEOUT).success());
        texts.push(
            files
                .iter()
                .map(|f| std::fs::read(run.out.path().join(f)).unwrap())
                .collect(),
        );
    }
    for (i, f) in files.iter().enumerate() {
        assert!(texts[0][i].len() > 1000, "{f} is too short");
        assert!(
            texts[0][i] == texts[1][i],
            "{f} differs between two lockstep runs of seeds 3 and 4"
        );
    }
}

#[test]
fn the_same_seed_in_lockstep_gives_byte_identical_results() {
    let config = small_config(5, "");
    let mut texts = Vec::new();
    for _ in 0..2 {
        let mut run = Launch::start(&["demo", "--seed", "4", "--quiet"], &config);
        assert!(run.finish(EPISODE_TIMEOUT).success());
        texts.push(std::fs::read(run.out.path().join("result.json")).unwrap());
    }
    assert!(texts[0].len() > 1000);
    assert!(
        texts[0] == texts[1],
        "result.json differs between two lockstep runs of seed 4"
    );
}

/// Kills `stage` once mid-episode (seed 3) and checks that it is restarted, that the episode
/// runs to its end and that no shared memory is left; returns the episode's `result.json`.
fn kill_stage_mid_episode(stage: &str) -> Vec<u8> {
    let mut run = Launch::start(
        &["demo", "--seed", "3", "--progress", "views"],
        &small_config(20, ""),
    );
    let line = run.wait_for_line(EPISODE_TIMEOUT, |l| l.contains("views=  4"));
    assert!(
        line.is_some(),
        "no progress line; output:\n{}",
        run.stdout.join("\n")
    );
    let pid = run.stage_pid(stage);
    // SAFETY: kill with the pid of a process this test's launcher started.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let status = run.finish(EPISODE_TIMEOUT);
    assert!(
        status.success(),
        "{status}; output:\n{}",
        run.stdout.join("\n")
    );
    let runinfo = run.json("run.json");
    let restarts = runinfo["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1, "{runinfo}");
    assert_eq!(restarts[0]["stage"], stage);
    assert_eq!(restarts[0]["exit"], "signal 9");
    if stage == "integrator" {
        // It resumed through the sim: one restore, one request (or more, until answered).
        let streams = &runinfo["streams"];
        assert_eq!(streams["pcag/map_restore"]["received"], 1, "{streams}");
        assert!(streams["pcag/resume_request"]["sent"].as_u64().unwrap() >= 1);
    }
    let result = run.json("result.json");
    assert_eq!(result["outcome"], "aborted");
    assert_eq!(
        result["reason"], "max_views",
        "the episode ran to its end: {result}"
    );
    assert_eq!(
        runinfo["leftover_shm_files"].as_array().unwrap().len(),
        0,
        "{runinfo}"
    );
    std::fs::read(run.out.path().join("result.json")).unwrap()
}

/// `result.json` of seed 3 without faults, as [`kill_stage_mid_episode`] runs it.
fn fault_free_result() -> Vec<u8> {
    let mut run = Launch::start(&["demo", "--seed", "3", "--quiet"], &small_config(20, ""));
    assert!(run.finish(EPISODE_TIMEOUT).success());
    std::fs::read(run.out.path().join("result.json")).unwrap()
}

/// In lockstep a killed integrator, planner, grasper or controller comes back to exactly the
/// state it would have had: the episode's result is byte-identical to the fault-free run.
fn a_killed_stage_leaves_the_result_unchanged(stage: &str) {
    let reference = fault_free_result();
    let killed = kill_stage_mid_episode(stage);
    assert!(reference.len() > 1000);
    assert!(
        killed == reference,
        "result.json after killing the {stage} differs from the fault-free run"
    );
}

/// A stage stopped (SIGSTOP) for less than the liveness timeout is waited for; one stopped for
/// longer is killed and restarted by the supervisor. Neither changes the lockstep result.
#[test]
fn a_stopped_stage_is_waited_for_or_restarted_and_the_result_is_unchanged() {
    let config = small_config(20, "[supervisor]\nliveness_timeout_s = 2.0\n");
    let mut reference = Launch::start(&["demo", "--seed", "3", "--quiet"], &config);
    assert!(reference.finish(EPISODE_TIMEOUT).success());
    let reference = std::fs::read(reference.out.path().join("result.json")).unwrap();

    let mut run = Launch::start(&["demo", "--seed", "3", "--progress", "views"], &config);
    let signal = |pid: i32, sig: i32| {
        // SAFETY: a signal to a process this test's launcher started.
        assert_eq!(unsafe { libc::kill(pid, sig) }, 0);
    };
    assert!(run
        .wait_for_line(EPISODE_TIMEOUT, |l| l.contains("views=  4"))
        .is_some());
    let planner = run.stage_pid("planner");
    signal(planner, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(500));
    signal(planner, libc::SIGCONT);
    assert!(run
        .wait_for_line(EPISODE_TIMEOUT, |l| l.contains("views=  8"))
        .is_some());
    // Stopped for good: only the supervisor's liveness check gets the episode going again.
    signal(run.stage_pid("grasper"), libc::SIGSTOP);
    let status = run.finish(EPISODE_TIMEOUT);
    assert!(status.success(), "{status}");
    let runinfo = run.json("run.json");
    let restarts = runinfo["restarts"].as_array().unwrap();
    assert_eq!(
        restarts.len(),
        1,
        "only the grasper is restarted: {runinfo}"
    );
    assert_eq!(restarts[0]["stage"], "grasper");
    let exit = restarts[0]["exit"].as_str().unwrap();
    assert!(exit.contains("no heartbeat"), "{exit}");
    let result = std::fs::read(run.out.path().join("result.json")).unwrap();
    assert!(
        result == reference,
        "result.json after stopping the planner and the grasper differs from the fault-free run"
    );
}

/// An integrator killed before the episode's first policy frame is released resumes from the
/// episode start: the sim holds no map yet, so the restarted integrator must get the
/// EpisodeStart before the frames sent again (it is stopped as soon as the stages are ready, so
/// that it integrates nothing, then killed). The result is byte-identical to the fault-free
/// run. A try where the first release came before the stop does not test that case and is
/// repeated; three such tries fail the test.
#[test]
fn an_integrator_killed_before_the_first_release_resumes_from_the_episode_start() {
    let reference = fault_free_result();
    for _ in 0..3 {
        let mut run = Launch::start(&["demo", "--seed", "3"], &small_config(20, ""));
        let ready = run
            .wait_for_line(EPISODE_TIMEOUT, |l| l.starts_with("stages ready"))
            .expect("the stages get ready");
        let integrator: i32 = ready
            .split("integrator=")
            .nth(1)
            .and_then(|rest| rest.split(' ').next())
            .and_then(|pid| pid.parse().ok())
            .unwrap_or_else(|| panic!("no integrator pid in {ready:?}"));
        // SAFETY: signals to a process this test's launcher started.
        assert_eq!(unsafe { libc::kill(integrator, libc::SIGSTOP) }, 0);
        std::thread::sleep(Duration::from_millis(300));
        assert_eq!(unsafe { libc::kill(integrator, libc::SIGKILL) }, 0);
        let status = run.finish(EPISODE_TIMEOUT);
        assert!(status.success(), "{status}: {}", run.stdout.join("\n"));
        let result = std::fs::read(run.out.path().join("result.json")).unwrap();
        assert!(
            result == reference,
            "result.json after killing the integrator at the episode's start differs from the \
             fault-free run"
        );
        let sim_log = std::fs::read_to_string(run.out.path().join("logs/sim.log")).unwrap();
        if sim_log.contains("resumes from frame 0 of episode 1") {
            return;
        }
    }
    panic!("in three tries the first policy frame was released before the integrator stopped");
}

#[test]
fn a_killed_integrator_resumes_and_the_result_is_unchanged() {
    a_killed_stage_leaves_the_result_unchanged("integrator");
}

#[test]
fn a_killed_grasper_resumes_and_the_result_is_unchanged() {
    a_killed_stage_leaves_the_result_unchanged("grasper");
}

#[test]
fn a_killed_controller_resumes_and_the_result_is_unchanged() {
    a_killed_stage_leaves_the_result_unchanged("controller");
}

#[test]
fn malformed_frames_are_rejected_counted_and_never_stall_the_episode() {
    let mut run = Launch::start(
        &["demo", "--seed", "2", "--quiet"],
        &small_config(8, "[sim]\ninject_bad_frame_every = 2\n"),
    );
    assert!(run.finish(EPISODE_TIMEOUT).success());
    let r = run.json("result.json");
    assert_eq!(r["reason"], "max_views");
    let integrator = &r["rejected"]["integrator"];
    // Bad frames cycle: NaN depth (accepted, every pixel skipped), wrong size, non-finite
    // intrinsics.
    assert!(
        integrator["frame_size"].as_u64().unwrap() >= 1,
        "{integrator}"
    );
    assert!(
        integrator["frame_intrinsics"].as_u64().unwrap() >= 1,
        "{integrator}"
    );
    let pixels = 320 * 240;
    assert!(
        integrator["invalid_pixels"].as_u64().unwrap() >= pixels,
        "an all-NaN frame was counted: {integrator}"
    );
    let runinfo = run.json("run.json");
    assert_eq!(
        runinfo["episodes"][0]["counters"]["sim"]["timeouts"], 0,
        "no lockstep wait timed out: {runinfo}"
    );
}

#[test]
fn a_bad_configuration_stops_start_up_and_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    for (text, key) in [
        ("[clock]\ncontrol_rate_hz = 1e6\n", "clock.control_rate_hz"),
        ("[controller]\nmax_speed = 1\n", "controller.max_speed"),
    ] {
        std::fs::write(&path, text).unwrap();
        let out = std::process::Command::new(pcag_tests::pcag_binary())
            .args(["demo", "--quiet", "--config"])
            .arg(&path)
            .arg("--out")
            .arg(dir.path().join("run"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "stderr does not name {key}: {err}");
        assert!(
            !dir.path().join("run").exists(),
            "nothing is started with a bad configuration"
        );
    }
}

#[test]
fn a_real_time_episode_follows_the_wall_clock_and_ends() {
    let mut run = Launch::start(
        &["demo", "--seed", "1", "--quiet", "--mode", "realtime"],
        &small_config(5, ""),
    );
    assert!(run.finish(EPISODE_TIMEOUT).success());
    let r = run.json("result.json");
    assert_eq!(r["reason"], "max_views", "{r}");
    assert_eq!(r["settings"]["clock"]["mode"], "realtime");
    let runinfo = run.json("run.json");
    // 5 views are 0.8–1.0 s of world time; real time cannot run much faster than that.
    assert!(runinfo["wall_time_s"].as_f64().unwrap() > 0.8, "{runinfo}");
}

#[test]
fn a_killed_planner_resumes_and_the_result_is_unchanged() {
    a_killed_stage_leaves_the_result_unchanged("planner");
}

#[test]
fn a_clutter_episode_explores_several_views_and_the_box_entropy_falls() {
    let mut run = Launch::start(&["demo", "--seed", "2", "--quiet"], &small_config(60, ""));
    assert!(run.finish(EPISODE_TIMEOUT).success());
    let r = run.json("result.json");
    assert_eq!(r["settings"]["planner"]["policy"], "average-entropy");
    let e = &r["exploration"];
    assert_eq!(e["plans"], 60, "{e}");
    assert!(e["distinct_views"].as_u64().unwrap() >= 2, "{e}");
    assert!(e["view_changes"].as_u64().unwrap() >= 1, "{e}");
    let (first, last) = (
        e["first_box_entropy"].as_f64().unwrap(),
        e["last_box_entropy"].as_f64().unwrap(),
    );
    assert!(last < first - 0.2, "box entropy {first} → {last}");
    // The camera went somewhere: at 5 cm/s, 12 s of world time allow up to 0.6 m.
    let distance = r["distance_m"].as_f64().unwrap();
    assert!(distance > 0.1 && distance < 0.65, "distance {distance}");
}

#[test]
fn a_single_episode_runs_with_a_ycb_mesh_and_with_a_builtin_object() {
    let ycb = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ycb");
    let ycb = ycb.to_str().unwrap();
    for (args, kind) in [(vec!["--objects", ycb], "mesh"), (vec![], "builtin")] {
        let mut all = vec!["demo", "--setup", "single", "--seed", "5", "--quiet"];
        all.extend(args);
        let mut run = Launch::start(&all, &small_config(5, ""));
        assert!(run.finish(EPISODE_TIMEOUT).success());
        let r = run.json("result.json");
        assert_eq!(r["setup"], "single");
        assert_eq!(r["reason"], "max_views", "{r}");
        let object = &r["scene"]["objects"][0];
        assert_eq!(object["kind"], kind, "{object}");
        assert!(object["mass_kg"].as_f64().unwrap() > 0.0);
        if kind == "mesh" {
            assert!(object["mesh_path"].as_str().unwrap().contains("ycb"));
        }
    }
}

#[test]
fn most_seeded_clutter_episodes_end_in_a_held_grasp() {
    let mut run = Launch::start(
        &[
            "episodes", "--seeds", "0..10", "--setup", "clutter", "--quiet",
        ],
        "",
    );
    assert!(run.finish(Duration::from_secs(3600)).success());
    let mut held = 0;
    let mut outcomes = Vec::new();
    for seed in 0..10 {
        let r = run.json(&format!("result-{seed}.json"));
        outcomes.push(format!("{seed}: {} ({})", r["outcome"], r["reason"]));
        if r["outcome"] == "success" {
            held += 1;
            assert_eq!(r["reason"], "held");
            // A success is an executed grasp with the probability that triggered it.
            assert_eq!(r["grasp"]["executed"], true, "{r}");
            assert!(r["grasp"]["probability"].as_f64().unwrap() >= 0.85);
            let search_time = r["search_time_s"].as_f64().unwrap();
            assert!(search_time > 0.0);
            // The planned grasp is recorded, and the hand closed where it was planned.
            let planned = &r["grasp"]["planned"];
            assert_eq!(r["grasp"]["decided"], true, "{r}");
            assert_eq!(planned["probability"], r["grasp"]["probability"]);
            let distance = (0..3)
                .map(|i| {
                    let a = planned["pose"]["position"][i].as_f64().unwrap();
                    let b = r["grasp"]["hand_pose"]["position"][i].as_f64().unwrap();
                    (a - b).powi(2)
                })
                .sum::<f64>()
                .sqrt();
            assert!(distance < 0.01, "closed {distance} m from the plan: {r}");
            // Views are counted up to the decision (5 Hz policy), execution separately.
            let views = r["views"].as_f64().unwrap();
            assert!(
                views <= search_time * 5.0 + 2.0,
                "{views} views in {search_time} s"
            );
            assert!(r["execution_views"].as_u64().unwrap() > 0, "{r}");
        }
    }
    assert!(held >= 7, "{held}/10 held: {outcomes:?}");
}

#[test]
fn round_and_curved_ycb_objects_are_grasped_and_held() {
    // The potted-meat can (seed 0, it walked across the table before the simulator supported
    // its wide base), the pear (1, the pads met its slopes), the tennis ball (4, no pair crossed
    // its unobserved interior) and the hammer held by its handle (6, it pivots in the fingers).
    let ycb = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ycb");
    let seeds = [0, 1, 4, 6];
    let list = seeds.map(|s| s.to_string()).join(",");
    let mut run = Launch::start(
        &[
            "episodes",
            "--seeds",
            &list,
            "--setup",
            "single",
            "--objects",
            ycb.to_str().unwrap(),
            "--quiet",
        ],
        "",
    );
    assert!(run.finish(Duration::from_secs(3600)).success());
    let mut held = 0;
    let mut outcomes = Vec::new();
    for seed in seeds {
        let r = run.json(&format!("result-{seed}.json"));
        let target = &r["scene"]["objects"][0]["mesh_path"];
        outcomes.push(format!(
            "{seed} {target}: {} ({})",
            r["outcome"], r["reason"]
        ));
        if r["reason"] == "held" {
            held += 1;
            assert!(r["grasp"]["probability"].as_f64().unwrap() >= 0.85);
        }
    }
    assert!(held >= 3, "{held}/4 held: {outcomes:?}");
}

/// The pids of the running stage processes of `stage` in the run with `prefix` (from /proc).
fn stage_pids(stage: &str, prefix: &str) -> Vec<i32> {
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = cmd
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if args.get(1).is_some_and(|a| a == stage) && args.iter().any(|a| a == prefix) {
            pids.push(pid);
        }
    }
    pids
}

#[test]
fn a_stage_that_keeps_dying_within_the_restart_window_ends_the_run() {
    let config = small_config(
        100,
        "[supervisor]\nrestart_burst = 2\nrestart_interval_s = 600\n",
    );
    let mut run = Launch::start(&["demo", "--seed", "3", "--progress", "views"], &config);
    assert!(run
        .wait_for_line(EPISODE_TIMEOUT, |l| l.contains("views=  2"))
        .is_some());
    let mut killed = Vec::new();
    for _ in 0..3 {
        // Wait for a planner that was not killed yet (the restarted one), then kill it.
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        let pid = loop {
            let fresh: Vec<i32> = stage_pids("planner", &run.prefix)
                .into_iter()
                .filter(|p| !killed.contains(p))
                .collect();
            if let Some(p) = fresh.first() {
                break *p;
            }
            assert!(
                std::time::Instant::now() < deadline,
                "no planner after {} kills",
                killed.len()
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        // SAFETY: kill with the pid of a process this test's launcher started.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
        killed.push(pid);
    }
    let status = run.finish(EPISODE_TIMEOUT);
    assert!(
        !status.success(),
        "the third death within the window ends the run: {status}"
    );
    // The launcher stopped the stages and removed the run's shared memory on its way out.
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        runtime::ipc::leftover_files(&run.prefix).is_empty(),
        "shared memory left: {:?}",
        runtime::ipc::leftover_files(&run.prefix)
    );
}

#[test]
fn malformed_commands_and_plans_are_rejected_counted_and_change_nothing() {
    let run_seed = |config: &str| {
        let mut run = Launch::start(&["demo", "--seed", "2", "--quiet"], config);
        assert!(run.finish(EPISODE_TIMEOUT).success());
        (run.json("result.json"), run.json("run.json"))
    };
    let (clean, _) = run_seed("");
    // Every stage's publisher sends garbage after some of its messages: the controller NaN
    // commands, replies to future states and future episodes; the planner and the grasper
    // NaN poses, out-of-range indices and probabilities, future episodes and future frames;
    // every stage statuses of unknown stages, of other processes and from the future.
    let (faulty, runinfo) = run_seed(
        "[controller]\ninject_bad_command_every = 40\n\
         [planner]\ninject_bad_plan_every = 1\n\
         [grasper]\ninject_bad_plan_every = 1\n\
         [supervisor]\ninject_bad_status_every = 2\n",
    );
    for key in [
        "outcome",
        "reason",
        "search_time_s",
        "distance_m",
        "views",
        "grasp",
    ] {
        assert_eq!(faulty[key], clean[key], "{key}: {faulty}");
    }
    // Wrong-episode counts depend on timing, and are in run.json rather than result.json.
    let count = |who: &str, kind: &str| {
        let counters = &runinfo["episodes"][0]["counters"][who];
        faulty["rejected"][who][kind]
            .as_u64()
            .or(counters[kind].as_u64())
            .unwrap_or_else(|| panic!("{who} {kind} is counted somewhere: {counters}"))
    };
    for kind in ["non_finite_command", "stale_sequence", "wrong_episode"] {
        assert!(
            count("sim", kind) >= 1,
            "sim {kind}: {}",
            faulty["rejected"]
        );
    }
    for kind in [
        "non_finite_pose",
        "bad_count",
        "wrong_episode",
        "stale_sequence",
        "non_finite_command",
    ] {
        assert!(
            count("controller", kind) >= 1,
            "controller {kind}: {}",
            faulty["rejected"]
        );
    }
    for kind in ["unknown_stage", "not_a_stage_process", "from_the_future"] {
        let n = runinfo["status_rejected"][kind].as_u64().unwrap();
        assert!(n >= 1, "launcher {kind}: {}", runinfo["status_rejected"]);
    }
    assert_eq!(
        runinfo["episodes"][0]["counters"]["sim"]["timeouts"], 0,
        "nothing stalled: {runinfo}"
    );
}
