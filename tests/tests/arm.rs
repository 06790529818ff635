//! The pipeline with the Panda between the controller and the world (`[robot] model =
//! "panda"`), in lockstep: clutter and single (YCB) episodes are grasped, the robot side counts
//! no miss and refuses no command, and the arm's reach is checked on the way.

use pcag_tests::{Launch, ARM};
use std::time::Duration;

/// Runs seeds 0–4 of `setup` with the arm and checks every result's robot record; returns how
/// many were held and a line per seed.
fn run_arm(setup: &str, extra_args: &[&str]) -> (usize, Vec<String>, u64) {
    let mut args = vec!["episodes", "--seeds", "0..5", "--setup", setup, "--quiet"];
    args.extend_from_slice(extra_args);
    let mut run = Launch::start(&args, ARM);
    assert!(run.finish(Duration::from_secs(3600)).success());
    let mut held = 0;
    let mut outcomes = Vec::new();
    let mut unreachable = 0;
    for seed in 0..5 {
        let r = run.json(&format!("result-{seed}.json"));
        let robot = &r["robot"];
        outcomes.push(format!(
            "{seed}: {} ({}) {robot}",
            r["outcome"], r["reason"]
        ));
        assert_eq!(robot["model"], "panda", "{r}");
        assert!(robot["cycles"].as_u64().unwrap() > 1000, "{robot}");
        // Lockstep waits for every command: nothing is late, and the IK's commands stay
        // within every limit the robot checks.
        assert_eq!(robot["missed_cycles"], 0, "{robot}");
        assert_eq!(robot["refused_limits"], 0, "{robot}");
        assert_eq!(robot["refused_non_finite"], 0, "{robot}");
        assert_eq!(robot["protective_stops"], 0, "{robot}");
        assert_eq!(robot["position_limit_holds"], 0, "{robot}");
        unreachable += robot["unreachable_views"].as_u64().unwrap()
            + robot["unreachable_grasps"].as_u64().unwrap();
        if r["reason"] == "held" {
            held += 1;
            assert!(r["grasp"]["probability"].as_f64().unwrap() >= 0.85);
        }
    }
    (held, outcomes, unreachable)
}

#[test]
fn clutter_and_ycb_episodes_with_the_arm_are_held_in_four_of_five_seeds_each() {
    let (held, outcomes, clutter_unreachable) = run_arm("clutter", &[]);
    assert!(held >= 4, "clutter: {held}/5 held: {outcomes:#?}");
    let ycb = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ycb");
    let (held, outcomes, single_unreachable) =
        run_arm("single", &["--objects", ycb.to_str().unwrap()]);
    assert!(held >= 4, "single: {held}/5 held: {outcomes:#?}");
    // From the default base some views and grasps are out of reach: the check has work.
    assert!(clutter_unreachable + single_unreachable > 0);
}
