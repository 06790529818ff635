//! The policy updates taken apart one by one: the processes' spans of each policy frame
//! ([`runtime::frame_spans`]) joined by episode and frame, so that the report can say what the
//! slowest updates spent their time on, which the stages' histograms cannot.
//!
//! An update runs from the sim sending a policy frame to the later of its two plans being
//! published. Along the path that decided its length it is cut into parts that add up to it
//! exactly: the frame's way to the integrator (with the wait for the robot state of its
//! exposure), the integration, the publication of the map, the map's way to the stage whose
//! plan came last, and that stage's computation until it published its plan.

use runtime::frame_spans::{read_spans, ReadSpan};
use std::collections::HashMap;
use std::fmt::Write;
use std::path::Path;

/// The spans an update is joined from.
const UPDATE: &str = "sim.policy_update";
const INTEGRATE: &str = "integrator.integrate";
const PUBLISH: &str = "integrator.publish";
const PLAN: &str = "planner.plan";
const GRASP: &str = "grasper.evaluate";

/// One policy update cut into its parts, ms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateParts {
    /// Episode (the run's number, as `run.json` lists it with its seed).
    pub episode: u32,
    /// The policy frame.
    pub frame: u64,
    /// The whole update.
    pub total: f64,
    /// From the frame sent to its integration's start.
    pub to_integration: f64,
    /// The integration.
    pub integration: f64,
    /// From the integration's end to the map published.
    pub publication: f64,
    /// From the map published to the later stage's start.
    pub to_later_stage: f64,
    /// The later stage's computation (planning or the grasp step) until its plan was
    /// published, where the update ends.
    pub later_stage: f64,
    /// Planning, whichever came later.
    pub planning: f64,
    /// The grasp step, whichever came later.
    pub grasp_step: f64,
    /// Whether the grasp plan was the later one.
    pub grasp_last: bool,
}

/// The updates of a run, and what could not be joined.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JoinedUpdates {
    /// The updates whose every span was found.
    pub updates: Vec<UpdateParts>,
    /// Updates lacking a span of their frame (a stage that skipped the frame, a process killed
    /// before writing its spans).
    pub unmatched: usize,
    /// Spans the processes dropped for want of room.
    pub dropped: u64,
}

/// Joins `spans` by episode and frame. Where a frame has a span twice (a restarted process
/// worked on it again), the later one counts.
pub fn join(spans: &[ReadSpan]) -> JoinedUpdates {
    let mut by_frame: HashMap<(&str, u32, u64), &ReadSpan> = HashMap::new();
    for s in spans {
        let key = (s.name.as_str(), s.episode, s.frame);
        let later = by_frame
            .get(&key)
            .is_none_or(|old| old.start_ns <= s.start_ns);
        if later {
            by_frame.insert(key, s);
        }
    }
    let ms = |from: u64, to: u64| (to as f64 - from as f64) / 1e6;
    let mut out = JoinedUpdates::default();
    for update in spans.iter().filter(|s| s.name == UPDATE) {
        let get = |name| by_frame.get(&(name, update.episode, update.frame)).copied();
        let (Some(integrate), Some(publish), Some(plan), Some(grasp)) =
            (get(INTEGRATE), get(PUBLISH), get(PLAN), get(GRASP))
        else {
            out.unmatched += 1;
            continue;
        };
        let grasp_last = grasp.end_ns >= plan.end_ns;
        let later = if grasp_last { grasp } else { plan };
        out.updates.push(UpdateParts {
            episode: update.episode,
            frame: update.frame,
            total: ms(update.start_ns, update.end_ns),
            to_integration: ms(update.start_ns, integrate.start_ns),
            integration: ms(integrate.start_ns, integrate.end_ns),
            publication: ms(integrate.end_ns, publish.end_ns),
            to_later_stage: ms(publish.end_ns, later.start_ns),
            later_stage: ms(later.start_ns, update.end_ns),
            planning: ms(plan.start_ns, plan.end_ns),
            grasp_step: ms(grasp.start_ns, grasp.end_ns),
            grasp_last,
        });
    }
    out
}

/// Reads every `*.spans*.csv` in `hist_dir` and joins them ([`join`]); a missing folder is a
/// run without spans.
pub fn read_dir(hist_dir: &Path) -> Result<JoinedUpdates, String> {
    let Ok(entries) = std::fs::read_dir(hist_dir) else {
        return Ok(JoinedUpdates::default());
    };
    let mut spans = Vec::new();
    let mut dropped = 0;
    for e in entries.flatten() {
        let path = e.path();
        let is_spans = path
            .file_name()
            .and_then(|f| f.to_str())
            .is_some_and(|f| f.contains(".spans") && f.ends_with(".csv"));
        if is_spans {
            let (mut read, d) = read_spans(&path)?;
            spans.append(&mut read);
            dropped += d;
        }
    }
    let mut joined = join(&spans);
    joined.dropped = dropped;
    Ok(joined)
}

/// The bands of updates by length that the table shows: a label and the part of the sorted
/// updates, as fractions.
const BANDS: [(&str, f64, f64); 4] = [
    ("fastest half", 0.0, 0.5),
    ("p50–p90", 0.5, 0.9),
    ("p90–p99", 0.9, 0.99),
    ("slowest 1 %", 0.99, 1.0),
];

/// A Markdown table of the updates in bands by length, each part's mean per band in ms, and
/// how often the grasp plan came last; `None` without updates.
pub fn table(updates: &[UpdateParts]) -> Option<String> {
    if updates.is_empty() {
        return None;
    }
    let mut sorted = updates.to_vec();
    sorted.sort_by(|a, b| a.total.total_cmp(&b.total));
    let n = sorted.len();
    let mut md = String::from(
        "| updates | count | update | frame to the integration | integration | publication | \
         map to the later stage | the later stage | planning | grasp step | grasp plan last \
         |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (label, from, to) in BANDS {
        let lo = (from * n as f64).floor() as usize;
        // The slowest band holds at least the slowest update.
        let hi = if to >= 1.0 {
            n
        } else {
            ((to * n as f64).floor() as usize).min(n - 1)
        };
        let band = &sorted[lo.min(hi)..hi];
        if band.is_empty() {
            continue;
        }
        let mean = |f: fn(&UpdateParts) -> f64| band.iter().map(f).sum::<f64>() / band.len() as f64;
        let last = band.iter().filter(|u| u.grasp_last).count();
        let _ = writeln!(
            md,
            "| {label} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} % |",
            band.len(),
            mean(|u| u.total),
            mean(|u| u.to_integration),
            mean(|u| u.integration),
            mean(|u| u.publication),
            mean(|u| u.to_later_stage),
            mean(|u| u.later_stage),
            mean(|u| u.planning),
            mean(|u| u.grasp_step),
            (100 * last + band.len() / 2) / band.len(),
        );
    }
    Some(md)
}

/// A Markdown table of the `count` slowest updates, slowest first, each with its seed (from
/// `seed_of`, the episode's number where it has none), frame and parts in ms, so that the maps
/// behind them can be found and replayed; `None` without updates.
pub fn slowest_table(
    updates: &[UpdateParts],
    count: usize,
    seed_of: impl Fn(u32) -> Option<u64>,
) -> Option<String> {
    if updates.is_empty() || count == 0 {
        return None;
    }
    let mut sorted = updates.to_vec();
    sorted.sort_by(|a, b| b.total.total_cmp(&a.total));
    let mut md = String::from(
        "| seed | frame | update | integration | publication | planning | grasp step | later |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for u in sorted.iter().take(count) {
        let seed =
            seed_of(u.episode).map_or_else(|| format!("episode {}", u.episode), |s| s.to_string());
        let _ = writeln!(
            md,
            "| {seed} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} |",
            u.frame,
            u.total,
            u.integration,
            u.publication,
            u.planning,
            u.grasp_step,
            if u.grasp_last { "grasp" } else { "planning" },
        );
    }
    Some(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn span(name: &str, episode: u32, frame: u64, start_us: u64, end_us: u64) -> ReadSpan {
        ReadSpan {
            name: name.into(),
            episode,
            frame,
            start_ns: start_us * 1000,
            end_ns: end_us * 1000,
        }
    }

    /// The spans of one update of frame `frame` starting at `t` µs: integration 3 ms after 0.2,
    /// publication 0.5, planning 2 ms, the grasp step `grasp_us`; the later stage published its
    /// plan 10 µs before its span ended.
    fn update(episode: u32, frame: u64, t: u64, grasp_us: u64) -> Vec<ReadSpan> {
        let published = t + 3700;
        let plan_end = published + 100 + 2000;
        let grasp_end = published + 50 + grasp_us;
        vec![
            span(INTEGRATE, episode, frame, t + 200, t + 3200),
            span(PUBLISH, episode, frame, t + 3210, published),
            span(PLAN, episode, frame, published + 100, plan_end),
            span(GRASP, episode, frame, published + 50, grasp_end),
            span(UPDATE, episode, frame, t, plan_end.max(grasp_end) - 10),
        ]
    }

    #[test]
    fn an_update_is_cut_into_parts_that_add_up_along_the_later_plan() {
        let mut spans = update(1, 3, 1_000, 5_000);
        spans.extend(update(1, 5, 200_000, 1_000));
        let joined = join(&spans);
        assert_eq!(joined.unmatched, 0);
        let [slow, fast] = joined.updates[..] else {
            panic!("{joined:?}")
        };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        // The grasp step came last: 0.2 + 3 + 0.5 + 0.05 + (5 − 0.01).
        assert!(slow.grasp_last);
        assert!(close(slow.total, 8.74), "{slow:?}");
        for (part, want) in [
            (slow.to_integration, 0.2),
            (slow.integration, 3.0),
            (slow.publication, 0.5),
            (slow.to_later_stage, 0.05),
            (slow.later_stage, 4.99),
            (slow.planning, 2.0),
            (slow.grasp_step, 5.0),
        ] {
            assert!(close(part, want), "{part} against {want}: {slow:?}");
        }
        // Planning came last in the other.
        assert!(!fast.grasp_last);
        assert!(close(fast.to_later_stage, 0.1) && close(fast.later_stage, 1.99));
        for u in [slow, fast] {
            let sum =
                u.to_integration + u.integration + u.publication + u.to_later_stage + u.later_stage;
            assert!(close(sum, u.total), "{u:?}");
        }
    }

    #[test]
    fn an_update_without_every_span_is_counted_and_a_restarted_stages_later_span_counts() {
        let mut spans = update(2, 7, 0, 1_000);
        // A restarted grasper evaluated frame 7 again, later and for longer.
        let published = 3700;
        spans.push(span(GRASP, 2, 7, published + 5_000, published + 9_000));
        // Frame 9 has no planner span (the planner skipped it).
        spans.extend(
            update(2, 9, 100_000, 1_000)
                .into_iter()
                .filter(|s| s.name != PLAN),
        );
        let joined = join(&spans);
        assert_eq!(joined.unmatched, 1);
        let [u] = joined.updates[..] else {
            panic!("{joined:?}")
        };
        assert!(u.grasp_last && (u.grasp_step - 4.0).abs() < 1e-9, "{u:?}");
    }

    #[test]
    fn the_table_puts_the_slowest_update_in_the_slowest_band() {
        let spans: Vec<ReadSpan> = (0..200)
            .flat_map(|k| {
                update(
                    1,
                    2 * k + 1,
                    k * 200_000,
                    if k == 17 { 9_000 } else { 1_000 },
                )
            })
            .collect();
        let joined = join(&spans);
        let md = table(&joined.updates).unwrap();
        let rows: Vec<&str> = md.lines().skip(2).collect();
        assert_eq!(rows.len(), 4, "{md}");
        // 100, 80, 18 and 2 updates; the slowest band holds the one with the long grasp step,
        // whose plan came last, and one whose planning did.
        assert!(rows[0].starts_with("| fastest half | 100 |"), "{md}");
        assert!(rows[2].starts_with("| p90–p99 | 18 |"), "{md}");
        assert!(rows[3].starts_with("| slowest 1 % | 2 |"), "{md}");
        assert!(rows[3].ends_with("| 50 % |"), "{md}");
        assert_eq!(table(&[]), None);
        // The slowest first, with its seed where the episode has one.
        let slow = slowest_table(&joined.updates, 2, |e| (e == 1).then_some(7)).unwrap();
        let rows: Vec<&str> = slow.lines().skip(2).collect();
        assert_eq!(rows.len(), 2, "{slow}");
        assert!(rows[0].starts_with("| 7 | 35 | 12.74 |"), "{slow}");
        assert!(
            rows[0].ends_with("| grasp |") && rows[1].ends_with("| planning |"),
            "{slow}"
        );
        let unknown = slowest_table(&joined.updates, 1, |_| None).unwrap();
        assert!(unknown.contains("| episode 1 | 35 |"), "{unknown}");
    }
}
