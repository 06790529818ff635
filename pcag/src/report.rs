//! The run folder: `result.json` (deterministic in lockstep: a function of configuration and
//! seed), `run.json` (what happened to the processes: restarts, exits, messages seen, leftover
//! shared memory), `config.toml`, and the merged latency summary.

use config::Config;
use runtime::latency::{new_histogram, percentile_text, read_histogram};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;
use wire::{
    read_fixed_str, ControllerPhase, EpisodeResult, HandPart, ObjectRecord, Outcome, OutcomeReason,
    Pose, RejectKind, Rejections, RobotCounters, Setup, ShapeKind, SurfaceError,
};

fn pose_json(p: &Pose) -> Value {
    json!({ "position": p.position, "orientation_xyzw": p.orientation_xyzw })
}

/// The hand's first contact before closing, where it is relative to the planned grasp
/// (`null` when the hand touched nothing): `hand_along_approach_m` is the hand's offset from
/// the grasp pose along the approach (−`PRE_GRASP_M` at the pre-grasp pose),
/// `hand_off_path_m` its distance from the approach line, `point_in_grasp` the contact in the
/// planned grasp frame.
fn collision_json(r: &EpisodeResult) -> Value {
    let c = &r.approach_contact;
    if c.touched == 0 {
        return Value::Null;
    }
    let body = match usize::try_from(c.object) {
        Ok(i) if i == r.target_index as usize => "target".to_string(),
        Ok(i) => format!("object {i}"),
        Err(_) => "table".to_string(),
    };
    let grasp = r.planned_grasp.pose.to_isometry();
    let hand = c.hand_pose.to_isometry();
    let approach = grasp.rotation * nalgebra::Vector3::z();
    let offset = hand.translation.vector - grasp.translation.vector;
    let along = offset.dot(&approach);
    let point = grasp.inverse() * nalgebra::Point3::from(c.point);
    json!({
        "part": HandPart::from_u32(c.part).map_or("unknown", |p| p.name()),
        "body": body,
        "phase": ControllerPhase::from_u32(c.phase).map_or("unknown", |p| p.name()),
        "point": c.point,
        "depth_m": c.depth,
        "point_in_grasp": [point.x, point.y, point.z],
        "hand_along_approach_m": along,
        "hand_off_path_m": (offset - approach * along).norm(),
        "hand_turn_deg": grasp.rotation.angle_to(&hand.rotation).to_degrees(),
    })
}

/// True for the counters that depend on wall-clock timing, not on configuration and seed:
/// messages of the previous episode still in flight when a stage learns of the new one, and
/// lockstep waits that took longer than the re-send timeout. They go to `run.json`.
fn timing_dependent(kind: RejectKind) -> bool {
    kind == RejectKind::WrongEpisode
}

/// Rejection counters by name that are a function of configuration and seed (for
/// `result.json`).
pub fn rejections_json(r: &Rejections) -> Value {
    let mut m = serde_json::Map::new();
    for kind in RejectKind::ALL
        .into_iter()
        .filter(|k| !timing_dependent(*k))
    {
        m.insert(kind.name().into(), json!(r.count(kind)));
    }
    m.insert("invalid_pixels".into(), json!(r.invalid_pixels));
    m.insert("clamps".into(), json!(r.clamps));
    m.insert("stops".into(), json!(r.stops));
    Value::Object(m)
}

/// The timing-dependent counters of one stage (for `run.json`).
fn timing_counters_json(r: &Rejections) -> Value {
    let mut m = serde_json::Map::new();
    for kind in RejectKind::ALL.into_iter().filter(|k| timing_dependent(*k)) {
        m.insert(kind.name().into(), json!(r.count(kind)));
    }
    m.insert("timeouts".into(), json!(r.timeouts));
    Value::Object(m)
}

/// One episode's entry in `run.json`: what depended on timing (counters by stage, wall time).
pub fn episode_timing_json(r: &EpisodeResult, wall_time_s: f64) -> Value {
    json!({
        "seed": r.seed,
        "episode": r.header.episode,
        "wall_time_s": wall_time_s,
        "counters": {
            "sim": timing_counters_json(&r.sim_rejections),
            "integrator": timing_counters_json(&r.integrator_rejections),
            "planner": timing_counters_json(&r.planner_rejections),
            "grasper": timing_counters_json(&r.grasper_rejections),
            "controller": timing_counters_json(&r.controller_rejections),
        },
    })
}

fn object_json(o: &ObjectRecord) -> Value {
    json!({
        "kind": ShapeKind::from_u32(o.kind).map_or("unknown", |k| k.name()),
        "is_target": o.is_target != 0,
        "size_m": o.size,
        "scale": o.scale,
        "mesh_path": read_fixed_str(&o.mesh_path),
        "pose": pose_json(&o.pose),
        "mass_kg": o.mass,
        "friction": o.friction,
        "surface_noise_m": o.surface_noise,
    })
}

/// The robot side's cycle contract in one episode (see the README's "Robot contract").
fn robot_json(c: &RobotCounters) -> Value {
    if c.arm == 0 {
        return json!({ "model": "free_flying" });
    }
    json!({
        "model": "panda",
        "cycles": c.cycles,
        "missed_cycles": c.missed,
        "longest_miss_run": c.longest_miss_run,
        "refused_non_finite": c.refused_non_finite,
        "refused_limits": c.refused_limits,
        "position_limit_holds": c.position_limit_holds,
        "ik_rate_limited": c.rate_limited,
        "unreachable_views": c.unreachable_views,
        "unreachable_grasps": c.unreachable_grasps,
        "sim_overruns": c.sim_overruns,
        "protective_stops": c.protective_stops,
        "recoveries": c.recoveries,
        "stopped_cycles": c.stopped_cycles,
    })
}

/// The map's surface error at the grasp decision (lockstep), in millimetres.
fn surface_json(e: &SurfaceError) -> Value {
    if e.points == 0 {
        return Value::Null;
    }
    json!({
        "points": e.points,
        "mean_mm": e.mean_m * 1e3,
        "median_mm": e.median_m * 1e3,
        "p90_mm": e.p90_m * 1e3,
    })
}

/// The `result.json` document of one episode.
pub fn result_json(r: &EpisodeResult, config: &Config) -> Value {
    let n = (r.object_count as usize).min(r.objects.len());
    let objects: Vec<Value> = r.objects[..n].iter().map(object_json).collect();
    let g = &r.grasp;
    let p = &r.planned_grasp;
    json!({
        "outcome": Outcome::from_u32(r.outcome).map_or("unknown", |o| o.name()),
        "reason": OutcomeReason::from_u32(r.reason).map_or("unknown", |o| o.name()),
        "setup": Setup::from_u32(r.setup).map_or("unknown", |s| s.name()),
        "seed": r.seed,
        "search_time_s": r.search_time_s,
        // From the grasp decision to the outcome (the lift and its hold included).
        "execution_time_s": (p.decided != 0)
            .then_some(r.header.world_time_ns as f64 * 1e-9 - r.search_time_s),
        "distance_m": r.distance_m,
        "views": r.views,
        "execution_views": r.execution_views,
        "grasp_probability": r.grasp_probability,
        "world_time_s": r.header.world_time_ns as f64 * 1e-9,
        "frames": r.frames,
        "control_steps": r.control_steps,
        "grasp": {
            "decided": p.decided != 0,
            "planned": {
                "pose": pose_json(&p.pose),
                "width_m": p.width,
                "probability": p.probability,
                "map_frame_seq": p.map_frame_seq,
            },
            "executed": g.executed != 0,
            "hand_pose": pose_json(&g.hand_pose),
            "opening_m": g.opening,
            "force_n": g.force,
            "probability": g.probability,
        },
        "collision": collision_json(r),
        "exploration": {
            "plans": r.exploration.plans,
            "distinct_views": r.exploration.distinct_views(),
            "view_changes": r.exploration.view_changes,
            "first_box_entropy": r.exploration.first_box_entropy,
            "last_box_entropy": r.exploration.last_box_entropy,
        },
        "scene": { "target_index": r.target_index, "objects": objects },
        "rejected": {
            "sim": rejections_json(&r.sim_rejections),
            "integrator": rejections_json(&r.integrator_rejections),
            "planner": rejections_json(&r.planner_rejections),
            "grasper": rejections_json(&r.grasper_rejections),
            "controller": rejections_json(&r.controller_rejections),
        },
        "robot": robot_json(&r.robot),
        "map_surface_error": surface_json(&r.map_surface),
        "physics": config.physics.summary(),
        "settings": serde_json::to_value(config).expect("the configuration serialises"),
    })
}

/// Writes a JSON document, pretty-printed, with a trailing newline.
pub fn write_json(path: &Path, value: &Value) -> Result<(), String> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    text.push('\n');
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// One row of the latency summary.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyRow {
    /// `stage.metric`.
    pub name: String,
    /// Samples.
    pub count: u64,
    /// Percentiles and maximum, µs.
    pub p50: u64,
    /// 90th percentile, µs.
    pub p90: u64,
    /// 99th percentile, µs.
    pub p99: u64,
    /// 99.9th percentile, µs.
    pub p999: u64,
    /// Maximum, µs.
    pub max: u64,
}

/// The seed in a `result-<seed>.json` file name.
pub fn seed_of(path: &Path) -> Option<u64> {
    let name = path.file_name()?.to_str()?;
    name.strip_prefix("result-")?
        .strip_suffix(".json")?
        .parse()
        .ok()
}

/// Histograms of one run by `stage.metric`, µs.
pub type Histograms = BTreeMap<String, hdrhistogram::Histogram<u64>>;

/// Reads every `<stage>.<metric>[-restartN].hdr` in `hist_dir` and merges them by
/// `stage.metric` (a restarted process adds to its predecessor's histogram). A missing folder
/// is an empty run.
pub fn read_histograms(hist_dir: &Path) -> Result<Histograms, String> {
    let mut merged = Histograms::new();
    add_histograms(hist_dir, &mut merged)?;
    Ok(merged)
}

/// Adds every histogram of `hist_dir` to `merged` by `stage.metric` (see [`read_histograms`]).
pub fn add_histograms(hist_dir: &Path, merged: &mut Histograms) -> Result<(), String> {
    let Ok(entries) = std::fs::read_dir(hist_dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let path = e.path();
        let Some(file) = path.file_name().and_then(|f| f.to_str()) else {
            continue;
        };
        let Some(stem) = file.strip_suffix(".hdr") else {
            continue;
        };
        let name = stem.split("-restart").next().unwrap_or(stem).to_string();
        let h = read_histogram(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        merged
            .entry(name)
            .or_insert_with(new_histogram)
            .add(&h)
            .map_err(|e| format!("{file}: {e:?}"))?;
    }
    Ok(())
}

/// The summary row of one histogram.
pub fn latency_row(name: &str, h: &hdrhistogram::Histogram<u64>) -> LatencyRow {
    LatencyRow {
        name: name.to_string(),
        count: h.len(),
        p50: h.value_at_quantile(0.5),
        p90: h.value_at_quantile(0.9),
        p99: h.value_at_quantile(0.99),
        p999: h.value_at_quantile(0.999),
        max: h.max(),
    }
}

/// Merges the histograms of `hist_dir` ([`read_histograms`]), writes the merged `.hgrm` files
/// into `merged/`, and returns the summary rows.
pub fn merge_latencies(hist_dir: &Path) -> Result<Vec<LatencyRow>, String> {
    let merged = read_histograms(hist_dir)?;
    if merged.is_empty() {
        return Ok(Vec::new());
    }
    let out_dir = hist_dir.join("merged");
    std::fs::create_dir_all(&out_dir).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for (name, h) in &merged {
        std::fs::write(
            out_dir.join(format!("{name}.hgrm")),
            percentile_text(h, 1.0),
        )
        .map_err(|e| e.to_string())?;
        rows.push(latency_row(name, h));
    }
    Ok(rows)
}

/// The latency summary as a text table.
pub fn latency_table(rows: &[LatencyRow]) -> String {
    let mut s = format!(
        "{:<34} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
        "stage.metric (µs)", "count", "p50", "p90", "p99", "p99.9", "max"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<34} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            r.name, r.count, r.p50, r.p90, r.p99, r.p999, r.max
        ));
    }
    s
}

/// The latency summary as JSON.
pub fn latency_json(rows: &[LatencyRow]) -> Value {
    Value::Array(
        rows.iter()
            .map(|r| json!({"name": r.name, "count": r.count, "p50_us": r.p50, "p90_us": r.p90, "p99_us": r.p99, "p999_us": r.p999, "max_us": r.max}))
            .collect(),
    )
}
