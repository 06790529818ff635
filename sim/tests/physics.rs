//! Grasp physics against cases whose answer is known from mechanics.

use config::{PhysicsConfig, PhysicsPreset};
use nalgebra::{Isometry3, Vector3};
use pcag_core::hand::grasp_frame;
use sim::physics::{run_grasp, GraspAttempt, GraspReport, TrialMotion};
use sim::scene::{Scene, SceneObject, Shape};
use wire::{Outcome, OutcomeReason};

fn upright(shape: Shape, x: f64, y: f64, mass: f64, friction: f64) -> SceneObject {
    let z = shape.half_height();
    SceneObject {
        shape,
        pose: Isometry3::translation(x, y, z),
        mass,
        friction,
        surface_noise: 0.0,
        shiny: None,
    }
}

fn light_box(mass: f64) -> SceneObject {
    // 5 cm across x (the narrow side), 8 cm along y, 10 cm tall.
    upright(
        Shape::Box {
            half: Vector3::new(0.025, 0.04, 0.05),
        },
        0.0,
        0.0,
        mass,
        0.5,
    )
}

fn top_grasp(o: &SceneObject, offset: Vector3<f64>, depth: f64) -> GraspAttempt {
    GraspAttempt::top_down(o, offset, depth)
}

fn grasp(
    objects: Vec<SceneObject>,
    target: usize,
    attempt: &GraspAttempt,
    cfg: &PhysicsConfig,
) -> GraspReport {
    let scene = Scene { objects, target };
    run_grasp(&scene, attempt, cfg, &TrialMotion::default())
}

fn assert_reason(r: &GraspReport, outcome: Outcome, reason: OutcomeReason) {
    assert_eq!(
        (r.verdict.outcome, r.verdict.reason),
        (outcome, reason),
        "report {r:?}"
    );
}

#[test]
fn a_centred_top_grasp_on_a_light_box_is_held() {
    let cfg = PhysicsConfig::default();
    let b = light_box(0.2);
    let r = grasp(
        vec![b.clone()],
        0,
        &top_grasp(&b, Vector3::zeros(), 0.03),
        &cfg,
    );
    assert_reason(&r, Outcome::Success, OutcomeReason::Held);
    // It was lifted with the hand (10 cm), not left behind or thrown.
    assert!((r.verdict.target_rise - 0.1).abs() < 0.01, "{r:?}");
    // The fingers stopped on the box's faces, 5 cm apart.
    assert!((r.closed_opening - 0.05).abs() < 0.002, "{r:?}");
}

#[test]
fn a_box_heavier_than_two_mu_f_over_g_is_dropped() {
    for preset in [PhysicsPreset::Pcag, PhysicsPreset::Paper] {
        let cfg = PhysicsConfig::preset(preset);
        let limit = cfg.liftable_mass_kg(cfg.effective_friction(0.5));
        for (factor, held) in [(0.75, true), (1.25, false)] {
            let b = light_box(factor * limit);
            let r = grasp(
                vec![b.clone()],
                0,
                &top_grasp(&b, Vector3::zeros(), 0.03),
                &cfg,
            );
            if held {
                assert_reason(&r, Outcome::Success, OutcomeReason::Held);
            } else {
                assert_reason(&r, Outcome::Failure, OutcomeReason::Slipped);
                assert!(r.verdict.target_rise < 0.02, "{preset:?}: {r:?}");
            }
        }
    }
}

#[test]
fn a_cylinder_grasped_two_centimetres_off_its_axis_slips_out() {
    let cfg = PhysicsConfig::default();
    // Diameter 3.5 cm. Offset 2 cm across the closing direction, the finger's inner edge
    // (1.05 cm from its centre) meets the surface where the normal is 33° from the closing
    // axis, outside the friction cone arctan(0.5) = 27°: the squeeze pushes the can out.
    let can = upright(
        Shape::Cylinder {
            radius: 0.0175,
            half_height: 0.06,
        },
        0.0,
        0.0,
        0.1,
        0.5,
    );
    let centred = grasp(
        vec![can.clone()],
        0,
        &top_grasp(&can, Vector3::zeros(), 0.03),
        &cfg,
    );
    assert_reason(&centred, Outcome::Success, OutcomeReason::Held);
    let off = top_grasp(&can, Vector3::new(0.0, 0.02, 0.0), 0.03);
    let r = grasp(vec![can], 0, &off, &cfg);
    assert_reason(&r, Outcome::Failure, OutcomeReason::Slipped);
    assert!(r.verdict.target_rise < 0.02, "{r:?}");
}

#[test]
fn a_grasp_whose_pre_grasp_pose_is_in_the_table_fails_before_closing() {
    let cfg = PhysicsConfig::default();
    let b = light_box(0.2);
    // Approach from below at 45°: the pre-grasp pose, PRE_GRASP_M back, lies under the table top.
    let at = Vector3::new(-0.03, 0.0, 0.03);
    let attempt = GraspAttempt {
        pose: grasp_frame(&at, &Vector3::new(1.0, 0.0, 1.0), &Vector3::y()),
        opening: 0.08,
    };
    let r = grasp(vec![b], 0, &attempt, &cfg);
    assert_reason(&r, Outcome::Failure, OutcomeReason::CollisionOnApproach);
    assert_eq!(
        r.steps, 0,
        "decided at the pre-grasp pose, before any motion"
    );
    assert_eq!(r.closed_opening, 0.0, "never closed");
    // Approaching too deep: the palm meets the box's top before the grasp pose.
    let b = light_box(0.2);
    let r = grasp(
        vec![b.clone()],
        0,
        &top_grasp(&b, Vector3::zeros(), 0.06),
        &cfg,
    );
    assert_reason(&r, Outcome::Failure, OutcomeReason::CollisionOnApproach);
    assert!(r.steps > 0 && r.closed_opening == 0.0, "{r:?}");
}

#[test]
fn closing_on_air_is_no_contact_and_grasping_another_object_is_the_wrong_object() {
    let cfg = PhysicsConfig::default();
    let b = light_box(0.2);
    let beside = upright(
        Shape::Box {
            half: Vector3::new(0.025, 0.025, 0.05),
        },
        0.2,
        0.0,
        0.1,
        0.5,
    );
    let air = top_grasp(&b, Vector3::new(0.0, 0.1, 0.0), 0.03);
    let r = grasp(vec![b.clone()], 0, &air, &cfg);
    assert_reason(&r, Outcome::Failure, OutcomeReason::NoContact);
    let r = grasp(
        vec![b.clone(), beside.clone()],
        1,
        &top_grasp(&b, Vector3::zeros(), 0.03),
        &cfg,
    );
    assert_reason(&r, Outcome::Failure, OutcomeReason::WrongObject);
}

/// A tall can as a mesh would give it: one hull whose round caps have 36 vertices.
fn prism_can(sides: usize, radius: f64, half_height: f64) -> SceneObject {
    use nalgebra::Point3;
    use sim::convex::ConvexPart;
    use sim::scene::{PartsShape, PartsSource};
    let mut pts = Vec::new();
    for k in 0..sides {
        let a = k as f64 * std::f64::consts::TAU / sides as f64;
        for z in [-half_height, half_height] {
            pts.push(Point3::new(radius * a.cos(), radius * a.sin(), z));
        }
    }
    let part = ConvexPart::hull(&pts).expect("a prism");
    let source = PartsSource::Mesh {
        path: "prism".into(),
        scale: Vector3::repeat(1.0),
    };
    let shape = Shape::Parts(std::sync::Arc::new(PartsShape::new(vec![part], source)));
    upright(shape, 0.0, 0.0, 0.2, 0.5)
}

/// Steps `scene` with the hand far above it for `seconds`; returns how far object 0 moved (m)
/// and turned (degrees).
fn left_alone(scene: &Scene, seconds: f64) -> (f64, f64) {
    let cfg = PhysicsConfig::default();
    let away = Isometry3::translation(0.0, 0.0, 1.0);
    let mut w = sim::physics::GraspWorld::new(scene, &cfg, away, 0.08);
    while w.time() < seconds {
        w.step(away);
    }
    let start = scene.objects[0].pose;
    let now = w.object_pose(0);
    (
        (now.translation.vector - start.translation.vector).norm(),
        (now.rotation * start.rotation.inverse())
            .angle()
            .to_degrees(),
    )
}

#[test]
fn a_tall_can_with_36_sided_caps_stands_still() {
    // 25 cm tall, 7.5 cm across (the chips can). On its cap's first four vertices alone (all
    // parry would use) it fell over within ten seconds.
    let can = prism_can(36, 0.0375, 0.125);
    let scene = Scene {
        objects: vec![can],
        target: 0,
    };
    let (moved, turned) = left_alone(&scene, 10.0);
    assert!(
        moved < 1e-3 && turned < 0.5,
        "moved {moved} m, turned {turned}°"
    );
}

#[test]
fn settling_brings_a_tipped_box_to_rest_before_the_episode() {
    // A box standing on one edge, rolled 30°, placed from its bounds: it falls onto a face.
    let half = Vector3::new(0.03, 0.05, 0.02);
    let roll = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 30f64.to_radians());
    let mut o = upright(Shape::Box { half }, 0.0, 0.0, 0.2, 0.5);
    o.pose.rotation = roll;
    let (lo, _) = o.aabb();
    o.pose.translation.vector.z -= lo[2];
    let mut objects = vec![o];
    let time = sim::physics::settle(&mut objects, &PhysicsConfig::default());
    assert!(
        time < sim::physics::settle::SETTLE_MAX_S,
        "at rest after {time} s"
    );
    let up = objects[0].pose.rotation * Vector3::z();
    let flat = [Vector3::y(), Vector3::z()]
        .iter()
        .any(|a| up.cross(a).norm() < 0.02);
    assert!(flat, "rests on a face: its z axis is {up:?}");
    // From the settled pose, the physics keeps it where the camera sees it.
    let scene = Scene { objects, target: 0 };
    let (moved, turned) = left_alone(&scene, 3.0);
    assert!(
        moved < 5e-4 && turned < 0.2,
        "moved {moved} m, turned {turned}°"
    );
}

#[test]
fn fingertips_just_above_the_table_are_no_collision_and_in_it_are() {
    // A 1.6 cm flat box; the fingertips pass the grasp frame's origin by 9 mm.
    let cfg = PhysicsConfig::default();
    let flat = upright(
        Shape::Box {
            half: Vector3::new(0.02, 0.05, 0.008),
        },
        0.0,
        0.0,
        0.1,
        0.5,
    );
    use pcag_core::hand::{FINGER_BASE_FROM_FLANGE, FINGER_SIZE, TCP_FROM_FLANGE};
    let tip = FINGER_BASE_FROM_FLANGE + FINGER_SIZE[2] - TCP_FROM_FLANGE;
    let top = 2.0 * 0.008;
    // Tips 0.5 mm above the table: held.
    let above = top_grasp(&flat, Vector3::zeros(), top - tip - 0.0005);
    let r = grasp(vec![flat.clone()], 0, &above, &cfg);
    assert_reason(&r, Outcome::Success, OutcomeReason::Held);
    // Tips 2 mm into the table: a collision on the approach.
    let into = top_grasp(&flat, Vector3::zeros(), top - tip + 0.002);
    let r = grasp(vec![flat], 0, &into, &cfg);
    assert_reason(&r, Outcome::Failure, OutcomeReason::CollisionOnApproach);
}

#[test]
fn a_hammer_held_by_its_handle_pivots_in_the_fingers_and_is_held() {
    // The YCB hammer lying flat, grasped across its handle 3.5 cm from the centre of its
    // bounds (an episode's grasp): its head swings down about the fingers' axis while it is
    // carried, so its centre rises about 7.8 cm for the hand's 10 cm. Held counts the rise
    // where the fingers hold it.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ycb/YcbHammer");
    let mut objects = vec![sim::scene::mesh_object(&dir).expect("the hammer of assets/ycb")];
    sim::physics::settle(&mut objects, &PhysicsConfig::default());
    let hammer = objects[0].clone();
    let offset = hammer.pose.rotation * Vector3::new(0.022, 0.035, 0.0);
    let half_height = hammer.shape.half_height();
    let attempt = top_grasp(&hammer, offset, half_height);
    let scene = Scene { objects, target: 0 };
    let r = run_grasp(
        &scene,
        &attempt,
        &PhysicsConfig::default(),
        &TrialMotion::default(),
    );
    assert_reason(&r, Outcome::Success, OutcomeReason::Held);
    assert!((r.verdict.target_rise - 0.1).abs() < 0.01, "{r:?}");
}
