//! The policy update taken apart: from the frame the sim sends to the later of the two plans
//! being published, what each stage on the way took, in the order the data flows.
//!
//! The pieces come from the stages' own histograms, so their percentiles do not add up (a p99
//! of one step and of another are rarely in the same update); their means do, roughly: the
//! integration runs once per camera frame, the planner and the grasper in parallel.

use crate::report::Histograms;
use std::fmt::Write;

/// The steps of one policy update: a label and the histogram that measures it.
pub const STEPS: [(&str, &str); 13] = [
    ("frame: sim → integrator", "integrator.frame_latency"),
    ("integration of one frame", "integrator.integrate"),
    (
        "of it, the integrator's thread off the CPU (or at the join)",
        "integrator.off_cpu",
    ),
    ("publish: the map into shared memory", "integrator.publish"),
    ("map: integrator → planner", "planner.map_latency"),
    ("view planning", "planner.plan"),
    ("of it, the planner off the CPU", "planner.off_cpu"),
    ("map: integrator → grasper", "grasper.map_latency"),
    ("grasp evaluation", "grasper.evaluate"),
    ("of it, the grasper off the CPU", "grasper.off_cpu"),
    (
        "plan: published → the sim's loop (not in the update)",
        "sim.plan_latency",
    ),
    ("the sim waiting for both plans", "sim.policy_wait"),
    (
        "policy update: frame sent → the later plan published",
        "sim.policy_update",
    ),
];

/// A Markdown table of [`STEPS`] (count, mean, p50, p99, max in ms) over the steps whose
/// histogram `histograms` holds; `None` when it holds none of them.
pub fn table(histograms: &Histograms) -> Option<String> {
    let ms = |us: f64| format!("{:.2}", us / 1000.0);
    let mut md = String::from(
        "| step | metric | count | mean | p50 | p99 | max |\n|---|---|---|---|---|---|---|\n",
    );
    let mut rows = 0;
    for (label, metric) in STEPS {
        let Some(h) = histograms.get(metric) else {
            continue;
        };
        rows += 1;
        let _ = writeln!(
            md,
            "| {label} | `{metric}` | {} | {} | {} | {} | {} |",
            h.len(),
            ms(h.mean()),
            ms(h.value_at_quantile(0.5) as f64),
            ms(h.value_at_quantile(0.99) as f64),
            ms(h.max() as f64),
        );
    }
    (rows > 0).then_some(md)
}

/// How many policy updates took longer than a policy period of `period_us` (the plans came
/// after the next frame was due), as a sentence; `None` without the update's histogram.
pub fn overruns(histograms: &Histograms, period_us: u64) -> Option<String> {
    let h = histograms.get("sim.policy_update")?;
    let over = h.count_between(period_us + 1, h.max().max(period_us + 1));
    Some(format!(
        "Policy updates longer than the policy period ({:.0} ms): {over} of {}.",
        period_us as f64 / 1000.0,
        h.len()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_follows_the_dataflow_and_skips_what_was_not_measured() {
        let mut histograms = Histograms::new();
        for (metric, us) in [
            ("sim.policy_update", 9_000u64),
            ("integrator.integrate", 3_000),
            ("sim.render", 5_000),
        ] {
            let mut h = runtime::latency::new_histogram();
            h.record(us).unwrap();
            histograms.insert(metric.to_string(), h);
        }
        let md = table(&histograms).unwrap();
        let lines: Vec<&str> = md.lines().collect();
        // Header, rule, then integration before the whole update; nothing else.
        assert_eq!(lines.len(), 4, "{md}");
        assert!(lines[2].starts_with("| integration of one frame |"), "{md}");
        assert!(lines[2].contains("| 1 | 3.00 |"), "{md}");
        assert!(lines[3].starts_with("| policy update"), "{md}");
        assert!(!md.contains("sim.render"));
        assert!(table(&Histograms::new()).is_none());
    }

    #[test]
    fn updates_longer_than_a_period_are_counted() {
        let mut h = runtime::latency::new_histogram();
        for us in [9_000u64, 150_000, 250_000, 400_000] {
            h.record(us).unwrap();
        }
        let mut histograms = Histograms::new();
        histograms.insert("sim.policy_update".into(), h);
        assert_eq!(
            overruns(&histograms, 200_000).unwrap(),
            "Policy updates longer than the policy period (200 ms): 2 of 4."
        );
        assert!(overruns(&Histograms::new(), 200_000).is_none());
    }
}
