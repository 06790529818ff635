//! The controller closed around a kinematic camera that follows every command exactly: it
//! reaches the chosen views along the sphere, never enters it, and never exceeds its limits.

use config::Config;
use controller::episode::Controller;
use nalgebra::{UnitQuaternion, Vector3};
use pcag_core::geometry::look_at;
use wire::{
    ControllerPhase, EpisodeStart, Header, Pose, Rejections, RobotState, ViewCandidate, ViewPlan,
    MAX_VIEW_CANDIDATES,
};

const CENTRE: [f64; 3] = [0.0, 0.0, 0.05];
const RADIUS: f64 = 0.35;

fn start() -> EpisodeStart {
    EpisodeStart {
        header: Header {
            episode: 1,
            ..Header::default()
        },
        target_min: [-0.03, -0.03, 0.0],
        target_max: [0.03, 0.03, 0.1],
        ..EpisodeStart::default()
    }
}

fn plan(seq: u64, t: u64, target: Vector3<f64>) -> ViewPlan {
    let mut candidates = [ViewCandidate::default(); MAX_VIEW_CANDIDATES];
    candidates[0].pose = Pose::from_isometry(&look_at(&target, &Vector3::from(CENTRE)));
    ViewPlan {
        header: Header {
            episode: 1,
            seq,
            world_time_ns: t,
            ..Header::default()
        },
        map_frame_seq: seq,
        view_index: 1,
        candidate_count: 1,
        chosen: 0,
        policy: 0,
        look_at: CENTRE,
        radius: RADIUS,
        camera_pose: Pose::default(),
        box_entropy: 0.0,
        rays: 0,
        voxels: 0,
        unreachable: 0,
        reserved: 0,
        rejections: Rejections::default(),
        map_rejections: Rejections::default(),
        candidates,
    }
}

fn on_sphere(polar_deg: f64, azimuth_deg: f64, r: f64) -> Vector3<f64> {
    let (t, p) = (polar_deg.to_radians(), azimuth_deg.to_radians());
    Vector3::from(CENTRE) + Vector3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()) * r
}

struct Run {
    min_radius: f64,
    max_speed: f64,
    max_accel: f64,
    final_error: f64,
    max_look_error: f64,
}

/// Runs `seconds` of 500 Hz control from `from`, with a fresh plan towards `to` every policy
/// period, integrating the commanded twist exactly.
fn run(from: Vector3<f64>, to: Vector3<f64>, seconds: f64) -> Run {
    let cfg = Config::default();
    let dt = 1.0 / cfg.clock.control_rate_hz;
    let mut c = Controller::new(&cfg);
    c.start_episode(&start());
    let mut position = from;
    let mut rotation: UnitQuaternion<f64> = look_at(&from, &Vector3::from(CENTRE)).rotation;
    let mut twist = [0.0; 6];
    let mut out = Run {
        min_radius: f64::INFINITY,
        max_speed: 0.0,
        max_accel: 0.0,
        final_error: 0.0,
        max_look_error: 0.0,
    };
    let steps = (seconds / dt) as u64;
    let per_policy = (cfg.clock.control_rate_hz / cfg.clock.policy_rate_hz) as u64;
    for k in 0..steps {
        let t = (k as f64 * dt * 1e9) as u64;
        if k % per_policy == 0 {
            c.offer_view(&plan(k / per_policy + 1, t, to));
        }
        let state = RobotState {
            header: Header {
                episode: 1,
                seq: k + 1,
                world_time_ns: t,
                ..Header::default()
            },
            camera_pose: Pose::from_isometry(&nalgebra::Isometry3::from_parts(
                position.into(),
                rotation,
            )),
            twist,
            policy_seq: u64::MAX,
            newest_frame_seq: k / per_policy + 1,
            ..RobotState::default()
        };
        let cmd = c.update(&state);
        assert_eq!(cmd.phase, ControllerPhase::Explore);
        let v = Vector3::from(cmd.linear);
        let w = Vector3::from(cmd.angular);
        let dv = (v - Vector3::new(twist[0], twist[1], twist[2])).norm() / dt;
        out.max_accel = out.max_accel.max(dv);
        out.max_speed = out.max_speed.max(v.norm());
        position += v * dt;
        rotation = UnitQuaternion::from_scaled_axis(w * dt) * rotation;
        twist = [v.x, v.y, v.z, w.x, w.y, w.z];
        out.min_radius = out
            .min_radius
            .min((position - Vector3::from(CENTRE)).norm());
        if k > steps / 2 {
            let axis = rotation * Vector3::z();
            let want = (Vector3::from(CENTRE) - position).normalize();
            out.max_look_error = out.max_look_error.max(axis.angle(&want));
        }
    }
    out.final_error = (position - to).norm();
    out
}

#[test]
fn moving_between_opposite_views_stays_on_or_outside_the_sphere_within_the_limits() {
    let cfg = Config::default().controller;
    let from = on_sphere(30.0, 0.0, RADIUS);
    let to = on_sphere(30.0, 180.0, RADIUS);
    let r = run(from, to, 12.0);
    assert!(
        r.min_radius >= RADIUS - 1e-9,
        "came within {} of the centre",
        r.min_radius
    );
    assert!(
        r.max_speed <= cfg.max_linear_speed_m_s + 1e-12,
        "speed {}",
        r.max_speed
    );
    assert!(
        r.max_accel <= cfg.max_linear_accel_m_s2 + 1e-9,
        "acceleration {}",
        r.max_accel
    );
    assert!(
        r.final_error < 0.005,
        "ended {} from the view",
        r.final_error
    );
    assert!(
        r.max_look_error < 2f64.to_radians(),
        "look error {}",
        r.max_look_error
    );
}

#[test]
fn from_outside_the_camera_approaches_the_sphere_without_entering_it() {
    let from = on_sphere(60.0, 90.0, RADIUS + 0.25);
    let to = on_sphere(15.0, 270.0, RADIUS);
    let r = run(from, to, 20.0);
    assert!(r.min_radius >= RADIUS - 1e-9, "min radius {}", r.min_radius);
    assert!(
        r.final_error < 0.005,
        "ended {} from the view",
        r.final_error
    );
}

#[test]
fn the_straight_line_would_cut_through_the_sphere_but_the_path_does_not() {
    // Opposite views on the 15° ring: the chord passes within 0.35·cos 15° of the centre.
    let from = on_sphere(15.0, 45.0, RADIUS);
    let to = on_sphere(15.0, 225.0, RADIUS);
    let chord_mid = (from + to) * 0.5 - Vector3::from(CENTRE);
    assert!(chord_mid.norm() < RADIUS - 0.01);
    let r = run(from, to, 8.0);
    assert!(r.min_radius >= RADIUS - 1e-9);
}
