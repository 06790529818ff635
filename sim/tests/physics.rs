//! Grasp physics against cases whose answer is known from mechanics.

use nalgebra::{Isometry3, Vector3};
use shm_types::config::{PhysicsConfig, PhysicsPreset};
use shm_types::hand::grasp_frame;
use shm_types::{Outcome, OutcomeReason};
use sim::physics::{run_grasp, GraspAttempt, GraspReport, TrialMotion};
use sim::scene::{Scene, SceneObject, Shape};

fn upright(shape: Shape, x: f64, y: f64, mass: f64, friction: f64) -> SceneObject {
    let z = shape.half_height();
    SceneObject {
        shape,
        pose: Isometry3::translation(x, y, z),
        mass,
        friction,
        surface_noise: 0.0,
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
    // Approach from below at 45°: the pre-grasp pose, 6 cm back, lies under the table top.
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
