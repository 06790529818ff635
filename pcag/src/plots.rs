//! The run report's PNG plots (plotters, bitmap backend, the DejaVu Sans font embedded from
//! `assets/fonts` so that a machine without fonts draws text too).
//!
//! - [`latency_percentiles`]: the HdrHistogram percentile plot of every stage's latencies.
//! - [`policy_timeline`]: what each policy update of one episode found (box entropy, grasp P).
//! - [`camera_path`]: a top view of one episode: objects, candidates, camera path, chosen
//!   views and the planned grasp.
//! - [`outcome_rates`]: success, failure and abort rates with 95 % Wilson intervals.

use crate::report::Histograms;
use crate::trace::EpisodeTrace;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use serde_json::Value;
use std::path::Path;
use std::sync::Once;

/// Size of every plot, pixels.
const SIZE: (u32, u32) = (1200, 800);
const FONT: &str = "sans-serif";

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn plot_err(e: impl std::fmt::Debug) -> String {
    format!("plotting: {e:?}")
}

fn register_embedded_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        if register_font(FONT, FontStyle::Normal, bytes).is_err() {
            eprintln!("pcag: the embedded DejaVu Sans font did not load; plots have no text");
        }
    });
}

fn canvas(path: &Path) -> Area<'_> {
    register_embedded_font();
    BitMapBackend::new(path, SIZE).into_drawing_area()
}

/// Colours of successive series.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Deepest percentile shown: 99.99 % (x = 4 on the `-log10(1 - q)` axis).
const MAX_NINES: f64 = 4.0;

fn nines_label(x: &f64) -> String {
    match x.round() as i64 {
        0 => "0%".into(),
        1 => "90%".into(),
        2 => "99%".into(),
        3 => "99.9%".into(),
        4 => "99.99%".into(),
        _ => String::new(),
    }
}

/// Points (x = -log10(1 - q), latency in ms) of one histogram, as far as its sample count
/// supports (no 99.99 % of 100 samples).
fn percentile_points(h: &hdrhistogram::Histogram<u64>) -> Vec<(f64, f64)> {
    let depth = (h.len().max(1) as f64).log10().min(MAX_NINES);
    let steps = (depth * 20.0).ceil() as usize;
    (0..=steps)
        .map(|i| {
            let x = (i as f64 / 20.0).min(depth);
            let q = 1.0 - 10f64.powf(-x);
            let v = h.value_at_quantile(q).max(1) as f64 * 1e-3;
            (x, v)
        })
        .collect()
}

fn percentile_panel(
    area: &Area,
    title: &str,
    series: &[(&str, &hdrhistogram::Histogram<u64>)],
) -> Result<(), String> {
    let all: Vec<Vec<(f64, f64)>> = series.iter().map(|(_, h)| percentile_points(h)).collect();
    let (lo, hi) = all
        .iter()
        .flatten()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi * 1.5)
    } else {
        (0.001, 1.0)
    };
    // Whole decades, so that the log axis is labelled at 0.01, 0.1, 1, 10 ms.
    let (lo, hi) = (
        10f64.powf(lo.log10().floor()),
        10f64.powf(hi.log10().ceil()),
    );
    // At least two decades: plotters labels every minor tick of a single one.
    let lo = if hi / lo < 99.0 { lo / 10.0 } else { lo };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(8)
        .margin_right(30)
        .x_label_area_size(32)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..MAX_NINES, (lo..hi).log_scale())
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_labels(5)
        .x_label_formatter(&nines_label)
        .x_desc("percentile")
        .y_desc("latency, ms")
        .label_style((FONT, 13))
        .draw()
        .map_err(plot_err)?;
    for (i, ((name, h), points)) in series.iter().zip(&all).enumerate() {
        let label = format!("{name} (n={})", h.len());
        draw_line(&mut chart, points, PALETTE[i % PALETTE.len()], label)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// Draws `points` as a 2-pixel line in `colour` with a legend entry.
fn draw_line<'a, X, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    points: &[(f64, f64)],
    colour: RGBColor,
    label: String,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .draw_series(LineSeries::new(
            points.iter().copied(),
            colour.stroke_width(2),
        ))
        .map_err(plot_err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
    Ok(())
}

/// The legend of the lines drawn with [`draw_line`], at `position`.
fn draw_legend<'a, X, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, 13))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err)
}

/// The percentile plot of every stage's histograms: one panel per stage (the policy update on
/// its own), x the percentile on the HdrHistogram "nines" axis, y the latency on a log scale.
pub fn latency_percentiles(histograms: &Histograms, path: &Path) -> Result<(), String> {
    let root = canvas(path);
    root.fill(&WHITE).map_err(plot_err)?;
    let (title, body) = root.split_vertically(40);
    title
        .draw_text(
            "Latency percentiles per stage (HdrHistogram; the right end is the deepest percentile the samples support)",
            &(FONT, 18).into_text_style(&title),
            (10, 10),
        )
        .map_err(plot_err)?;
    type Pick<'a> = &'a dyn Fn(&str) -> bool;
    let panels: [(&str, Pick); 6] = [
        ("policy update: frame sent → both plans back", &|n| {
            n == "sim.policy_update"
        }),
        ("sim", &|n| {
            n.starts_with("sim.") && n != "sim.policy_update"
        }),
        ("integrator", &|n| n.starts_with("integrator.")),
        ("planner", &|n| n.starts_with("planner.")),
        ("grasper", &|n| n.starts_with("grasper.")),
        ("controller", &|n| n.starts_with("controller.")),
    ];
    for ((title, pick), area) in panels.iter().zip(body.split_evenly((3, 2))) {
        let series: Vec<(&str, &hdrhistogram::Histogram<u64>)> = histograms
            .iter()
            .filter(|(n, h)| pick(n) && !h.is_empty())
            .map(|(n, h)| (n.as_str(), h))
            .collect();
        if series.is_empty() {
            area.draw_text(
                &format!("{title}: no samples"),
                &(FONT, 16).into_text_style(&area),
                (20, 20),
            )
            .map_err(plot_err)?;
            continue;
        }
        percentile_panel(&area, title, &series)?;
    }
    root.present().map_err(plot_err)
}

/// What each policy update of one episode found: the target box's mean entropy per view plan
/// (top) and the best grasp's probability per grasp plan with the threshold and the decision
/// (bottom), over world time.
pub fn policy_timeline(trace: &EpisodeTrace, result: &Value, path: &Path) -> Result<(), String> {
    let root = canvas(path);
    root.fill(&WHITE).map_err(plot_err)?;
    let end = result["world_time_s"].as_f64().unwrap_or(1.0).max(0.2);
    let decision = result["grasp"]["decided"]
        .as_bool()
        .unwrap_or(false)
        .then(|| result["search_time_s"].as_f64())
        .flatten();
    let threshold = result["settings"]["grasper"]["probability_threshold"].as_f64();
    let heading = format!(
        "Seed {}: {} ({}); {} view plans, {} grasp plans",
        trace.seed,
        result["outcome"].as_str().unwrap_or("?"),
        result["reason"].as_str().unwrap_or("?"),
        trace.views.len(),
        trace.grasps.len()
    );
    let root = root.titled(&heading, (FONT, 22)).map_err(plot_err)?;
    let (top, bottom) = root.split_vertically(SIZE.1 / 2 - 20);

    let entropy_max = trace
        .views
        .iter()
        .map(|v| v.box_entropy)
        .fold(0.0f64, f64::max)
        .max(0.1)
        * 1.1;
    let mut chart = ChartBuilder::on(&top)
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..end, 0.0..entropy_max)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("world time, s")
        .y_desc("target box mean entropy, nats")
        .label_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    let entropy: Vec<(f64, f64)> = trace
        .views
        .iter()
        .map(|v| (v.world_time_s, v.box_entropy))
        .collect();
    if let Some(t) = decision {
        chart
            .draw_series([Rectangle::new(
                [(t, 0.0), (end, entropy_max)],
                RGBColor(200, 200, 200).mix(0.35).filled(),
            )])
            .map_err(plot_err)?;
        chart
            .draw_series([Text::new(
                "grasp execution (the camera moves with the hand)",
                (t + 0.01 * end, entropy_max * 0.95),
                (FONT, 15),
            )])
            .map_err(plot_err)?;
    }
    chart
        .draw_series(LineSeries::new(
            entropy.iter().copied(),
            PALETTE[0].stroke_width(2),
        ))
        .map_err(plot_err)?;
    chart
        .draw_series(
            entropy
                .iter()
                .map(|p| Circle::new(*p, 3, PALETTE[0].filled())),
        )
        .map_err(plot_err)?;
    if let Some(t) = decision {
        chart
            .draw_series(LineSeries::new(
                [(t, 0.0), (t, entropy_max)],
                RED.stroke_width(2),
            ))
            .map_err(plot_err)?;
    }

    let mut chart = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..end, 0.0..1.05)
        .map_err(plot_err)?;
    if let Some(t) = decision {
        chart
            .draw_series([Rectangle::new(
                [(t, 0.0), (end, 1.05)],
                RGBColor(200, 200, 200).mix(0.35).filled(),
            )])
            .map_err(plot_err)?;
    }
    chart
        .configure_mesh()
        .x_desc("world time, s")
        .y_desc("best grasp probability P")
        .label_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    chart
        .draw_series(
            trace
                .grasps
                .iter()
                .filter(|g| g.found)
                .map(|g| Circle::new((g.world_time_s, g.probability), 4, PALETTE[2].filled())),
        )
        .map_err(plot_err)?
        .label("collision-free grasp found")
        .legend(|(x, y)| Circle::new((x + 9, y), 4, PALETTE[2].filled()));
    chart
        .draw_series(
            trace
                .grasps
                .iter()
                .filter(|g| !g.found)
                .map(|g| Cross::new((g.world_time_s, 0.0), 4, BLACK.stroke_width(1))),
        )
        .map_err(plot_err)?
        .label("no grasp")
        .legend(|(x, y)| Cross::new((x + 9, y), 4, BLACK.stroke_width(1)));
    if let Some(p) = threshold {
        chart
            .draw_series(LineSeries::new([(0.0, p), (end, p)], BLUE.stroke_width(1)))
            .map_err(plot_err)?
            .label(format!("threshold P = {p}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE.stroke_width(1)));
    }
    if let Some(t) = decision {
        chart
            .draw_series(LineSeries::new([(t, 0.0), (t, 1.05)], RED.stroke_width(2)))
            .map_err(plot_err)?
            .label(format!("grasp decided at {t:.2} s"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)
}

/// Yaw (rotation about z) of a pose's quaternion (x, y, z, w).
fn yaw(q: &[f64]) -> f64 {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn array3(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    Some([
        a.first()?.as_f64()?,
        a.get(1)?.as_f64()?,
        a.get(2)?.as_f64()?,
    ])
}

/// The footprint of a scene object on the table: a circle for a cylinder, else its rotated
/// bounding rectangle.
fn footprint(object: &Value) -> Option<Vec<(f64, f64)>> {
    let p = array3(&object["pose"]["position"])?;
    let q: Vec<f64> = object["pose"]["orientation_xyzw"]
        .as_array()?
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    let size = array3(&object["size_m"])?;
    if q.len() != 4 {
        return None;
    }
    if object["kind"] == "cylinder" {
        let r = 0.5 * size[0];
        return Some(
            (0..=32)
                .map(|i| {
                    let a = i as f64 / 32.0 * std::f64::consts::TAU;
                    (p[0] + r * a.cos(), p[1] + r * a.sin())
                })
                .collect(),
        );
    }
    let (s, c) = yaw(&q).sin_cos();
    let (hx, hy) = (0.5 * size[0], 0.5 * size[1]);
    Some(
        [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)]
            .iter()
            .map(|(x, y)| (p[0] + c * x - s * y, p[1] + s * x + c * y))
            .collect(),
    )
}

/// A top view of one episode: the objects' footprints (the target in orange), the view
/// candidates of the first plan, the camera path through every plan's frame, the views the
/// planner chose, and the planned grasp (its closing line, as wide as planned).
pub fn camera_path(trace: &EpisodeTrace, result: &Value, path: &Path) -> Result<(), String> {
    let root = canvas(path);
    root.fill(&WHITE).map_err(plot_err)?;
    let heading = format!(
        "Seed {}: camera path seen from above; {} ({})",
        trace.seed,
        result["outcome"].as_str().unwrap_or("?"),
        result["reason"].as_str().unwrap_or("?"),
    );
    let root = root.titled(&heading, (FONT, 22)).map_err(plot_err)?;
    let objects = result["scene"]["objects"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    let mut extend = |x: f64, y: f64| {
        xs.push(x);
        ys.push(y);
    };
    for o in &objects {
        for (x, y) in footprint(o).unwrap_or_default() {
            extend(x, y);
        }
    }
    for v in &trace.views {
        extend(v.camera[0], v.camera[1]);
        for c in &v.candidates {
            extend(c.position[0], c.position[1]);
        }
    }
    let (x0, x1) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(*v), a.1.max(*v))
    });
    let (y0, y1) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(*v), a.1.max(*v))
    });
    if !(x0.is_finite() && y0.is_finite()) {
        return Err("nothing to draw: no objects and no view plans".into());
    }
    // Equal scales on both axes: a square region around everything, in a square plot.
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let half = 0.5 * (x1 - x0).max(y1 - y0) * 1.1 + 0.02;
    let (left, right) = root.split_horizontally(SIZE.1 - 40);
    let mut chart = ChartBuilder::on(&left)
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("world x, m")
        .y_desc("world y, m")
        .label_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    let orange = RGBColor(255, 150, 30);
    for o in &objects {
        let Some(points) = footprint(o) else { continue };
        let target = o["is_target"].as_bool().unwrap_or(false);
        let fill = if target {
            orange.mix(0.7)
        } else {
            RGBColor(150, 150, 150).mix(0.5)
        };
        chart
            .draw_series([Polygon::new(points.clone(), fill.filled())])
            .map_err(plot_err)?;
        chart
            .draw_series([PathElement::new(points, BLACK.stroke_width(1))])
            .map_err(plot_err)?;
    }
    let legend_box = |colour: RGBAColor| {
        move |(x, y): (i32, i32)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
    };
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
        .map_err(plot_err)?
        .label("target")
        .legend(legend_box(orange.mix(0.7)));
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
        .map_err(plot_err)?
        .label("other objects")
        .legend(legend_box(RGBColor(150, 150, 150).mix(0.5)));
    if let Some(first) = trace.views.first() {
        chart
            .draw_series(first.candidates.iter().map(|c| {
                Circle::new(
                    (c.position[0], c.position[1]),
                    5,
                    RGBColor(120, 120, 120).stroke_width(1),
                )
            }))
            .map_err(plot_err)?
            .label("view candidates (first plan)")
            .legend(|(x, y)| Circle::new((x + 7, y), 5, RGBColor(120, 120, 120).stroke_width(1)));
    }
    let camera: Vec<(f64, f64)> = trace
        .views
        .iter()
        .map(|v| (v.camera[0], v.camera[1]))
        .collect();
    chart
        .draw_series(LineSeries::new(
            camera.iter().copied(),
            PALETTE[0].stroke_width(2),
        ))
        .map_err(plot_err)?
        .label("camera path (at each plan's frame)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], PALETTE[0].stroke_width(2)));
    if let Some(start) = camera.first() {
        chart
            .draw_series([TriangleMarker::new(*start, 8, PALETTE[0].filled())])
            .map_err(plot_err)?
            .label("camera start")
            .legend(|(x, y)| TriangleMarker::new((x + 7, y), 6, PALETTE[0].filled()));
    }
    let mut chosen: Vec<(f64, f64)> = Vec::new();
    for v in &trace.views {
        if let Some(c) = v.candidates.get(v.chosen as usize) {
            let p = (c.position[0], c.position[1]);
            if !chosen
                .iter()
                .any(|q| (q.0 - p.0).abs() < 1e-6 && (q.1 - p.1).abs() < 1e-6)
            {
                chosen.push(p);
            }
        }
    }
    chart
        .draw_series(
            chosen
                .iter()
                .map(|p| Circle::new(*p, 6, PALETTE[2].filled())),
        )
        .map_err(plot_err)?
        .label("chosen next-best views")
        .legend(|(x, y)| Circle::new((x + 7, y), 6, PALETTE[2].filled()));
    let planned = &result["grasp"]["planned"];
    if result["grasp"]["decided"].as_bool().unwrap_or(false) {
        if let (Some(p), Some(q)) = (
            array3(&planned["pose"]["position"]),
            planned["pose"]["orientation_xyzw"].as_array(),
        ) {
            let q: Vec<f64> = q.iter().filter_map(Value::as_f64).collect();
            let width = planned["width_m"].as_f64().unwrap_or(0.0).max(0.005);
            if q.len() == 4 {
                let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    q[3], q[0], q[1], q[2],
                ));
                let y = rot * nalgebra::Vector3::y() * (0.5 * width);
                let a = (p[0] - y.x, p[1] - y.y);
                let b = (p[0] + y.x, p[1] + y.y);
                chart
                    .draw_series([PathElement::new(vec![a, b], RED.stroke_width(4))])
                    .map_err(plot_err)?
                    .label(format!(
                        "planned grasp (closing line, {:.1} cm)",
                        width * 100.0
                    ))
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(4))
                    });
                chart
                    .draw_series([Cross::new((p[0], p[1]), 6, RED.stroke_width(2))])
                    .map_err(plot_err)?;
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err)?;
    let style = (FONT, 17).into_text_style(&right);
    let mut lines = vec![
        format!("outcome: {}", result["outcome"].as_str().unwrap_or("?")),
        format!("reason: {}", result["reason"].as_str().unwrap_or("?")),
        format!(
            "search time: {:.2} s",
            result["search_time_s"].as_f64().unwrap_or(0.0)
        ),
        format!(
            "camera distance: {:.3} m",
            result["distance_m"].as_f64().unwrap_or(0.0)
        ),
        format!("views before the decision: {}", result["views"]),
        format!("distinct chosen views: {}", chosen.len()),
    ];
    if result["grasp"]["decided"].as_bool().unwrap_or(false) {
        lines.push(format!(
            "planned P: {:.3}",
            planned["probability"].as_f64().unwrap_or(0.0)
        ));
    } else {
        lines.push("no grasp was decided".into());
    }
    lines.push(String::new());
    lines.push("The camera path joins the camera".into());
    lines.push("positions of the frames each view".into());
    lines.push("plan was computed from.".into());
    for (i, line) in lines.iter().enumerate() {
        right
            .draw_text(line, &style, (10, 60 + 28 * i as i32))
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)
}

type CategoryChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart of one category per unit of x (labelled in its middle) and y from 0 to `top`.
fn category_chart<'a, 'b>(
    root: &'a Area<'b>,
    title: &str,
    labels: &[String],
    top: f64,
    y_desc: &str,
) -> Result<CategoryChart<'a, 'b>, String> {
    let n = labels.len().max(1) as f64;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 22))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..n, 0.0..top)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(labels.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 0.01 {
                labels.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

/// One rate with its interval, for [`outcome_rates`].
pub struct Rate {
    /// What it is (for example "success").
    pub label: String,
    /// The proportion.
    pub value: f64,
    /// Its 95 % interval.
    pub interval: (f64, f64),
}

/// Bars of success, failure and abort rates with 95 % Wilson intervals as error bars.
pub fn outcome_rates(title: &str, rates: &[Rate], path: &Path) -> Result<(), String> {
    let root = canvas(path);
    root.fill(&WHITE).map_err(plot_err)?;
    let labels: Vec<String> = rates.iter().map(|r| r.label.clone()).collect();
    let mut chart = category_chart(
        &root,
        title,
        &labels,
        100.0,
        "episodes, % (bar: rate; line: 95 % Wilson interval)",
    )?;
    for (i, r) in rates.iter().enumerate() {
        let x = i as f64;
        let colour = PALETTE[i % PALETTE.len()];
        chart
            .draw_series([Rectangle::new(
                [(x + 0.2, 0.0), (x + 0.8, r.value * 100.0)],
                colour.mix(0.7).filled(),
            )])
            .map_err(plot_err)?;
        let (lo, hi) = (r.interval.0 * 100.0, r.interval.1 * 100.0);
        chart
            .draw_series([
                PathElement::new(vec![(x + 0.5, lo), (x + 0.5, hi)], BLACK.stroke_width(2)),
                PathElement::new(vec![(x + 0.4, lo), (x + 0.6, lo)], BLACK.stroke_width(2)),
                PathElement::new(vec![(x + 0.4, hi), (x + 0.6, hi)], BLACK.stroke_width(2)),
            ])
            .map_err(plot_err)?;
        chart
            .draw_series([Text::new(
                format!("{:.0} % [{lo:.0}, {hi:.0}]", r.value * 100.0),
                // At the foot of the bar, clear of the interval's whiskers.
                (x + 0.22, 3.0),
                (FONT, 16),
            )])
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)
}

/// One column of points per group (a strip plot: every value, spread sideways by a fixed
/// pattern so that equal values stay visible), with the group's mean as a bar.
pub fn distributions(
    title: &str,
    y_desc: &str,
    groups: &[(String, Vec<f64>)],
    path: &Path,
) -> Result<(), String> {
    let root = canvas(path);
    root.fill(&WHITE).map_err(plot_err)?;
    let top = groups
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .fold(0.0f64, f64::max)
        .max(1e-3)
        * 1.1;
    let labels: Vec<String> = groups
        .iter()
        .map(|(l, v)| format!("{l} (n={})", v.len()))
        .collect();
    let mut chart = category_chart(&root, title, &labels, top, y_desc)?;
    for (i, (_, values)) in groups.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let x0 = i as f64 + 0.5;
        chart
            .draw_series(values.iter().enumerate().map(|(k, v)| {
                // Golden-ratio spread in [-0.3, 0.3]: deterministic and even.
                let dx = ((k as f64 * 0.618_034) % 1.0 - 0.5) * 0.6;
                Circle::new((x0 + dx, *v), 3, colour.mix(0.6).filled())
            }))
            .map_err(plot_err)?;
        if let Some((mean, _)) = crate::stats::mean_std(values) {
            chart
                .draw_series([PathElement::new(
                    vec![(x0 - 0.35, mean), (x0 + 0.35, mean)],
                    BLACK.stroke_width(3),
                )])
                .map_err(plot_err)?;
        }
    }
    root.present().map_err(plot_err)
}

/// One process's line in [`rss_over_time`].
#[derive(Debug, Clone)]
pub struct RssLine {
    /// Legend entry (stage and pid).
    pub label: String,
    /// Colour index (the stage's).
    pub colour: usize,
    /// (wall time s, private resident memory MiB).
    pub points: Vec<(f64, f64)>,
}

/// Private resident memory (RssAnon) of each process of a soak over wall time, one line per
/// process (a restarted stage starts a new line).
pub fn rss_over_time(series: &[RssLine], path: &Path) -> Result<(), String> {
    let root = canvas(path);
    root.fill(&WHITE).map_err(plot_err)?;
    let t_max = series
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.0))
        .fold(1.0f64, f64::max);
    let mib_max = series
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.1))
        .fold(1.0f64, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Private resident memory (RssAnon) per process; a restarted stage starts a new line",
            (FONT, 20),
        )
        .margin(12)
        .margin_right(30)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max, 0.0..mib_max)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("wall time, s")
        .y_desc("RssAnon, MiB")
        .label_style((FONT, 14))
        .draw()
        .map_err(plot_err)?;
    for line in series {
        let colour = PALETTE[line.colour % PALETTE.len()];
        draw_line(&mut chart, &line.points, colour, line.label.clone())?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present().map_err(plot_err)
}
