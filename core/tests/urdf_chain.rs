//! The modified-DH model of the Panda against an independent description: franka_description's
//! URDF joints (`assets/franka/panda_arm.urdf`), on 1000 random configurations.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use pcag_core::arm::panda::{grasp_in_flange, DOF, PANDA_LIMITS};
use pcag_core::arm::Kinematics;

/// A URDF joint: its origin in the parent link, and whether it turns about its z.
struct UrdfJoint {
    origin: Isometry3<f64>,
    revolute: bool,
    limits: Option<(f64, f64, f64)>,
}

fn numbers(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|v| v.parse().unwrap()).collect()
}

/// The joints from `panda_link0` to `panda_hand_tcp`, in chain order.
fn chain() -> Vec<UrdfJoint> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/franka/panda_arm.urdf"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let joints: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("joint"))
        .collect();
    let child_of = |n: &roxmltree::Node, tag: &str| {
        n.children()
            .find(|c| c.has_tag_name(tag))
            .and_then(|c| c.attribute("link"))
            .unwrap()
            .to_string()
    };
    let mut link = "panda_link0".to_string();
    let mut out = Vec::new();
    while link != "panda_hand_tcp" {
        let j = joints
            .iter()
            .find(|j| child_of(j, "parent") == link)
            .unwrap_or_else(|| panic!("no joint after {link}"));
        let origin = j.children().find(|c| c.has_tag_name("origin")).unwrap();
        let xyz = numbers(origin.attribute("xyz").unwrap());
        let rpy = numbers(origin.attribute("rpy").unwrap());
        let revolute = j.attribute("type") == Some("revolute");
        if revolute {
            let axis = j.children().find(|c| c.has_tag_name("axis")).unwrap();
            assert_eq!(numbers(axis.attribute("xyz").unwrap()), vec![0.0, 0.0, 1.0]);
        }
        let limits = j.children().find(|c| c.has_tag_name("limit")).map(|l| {
            let f = |k| l.attribute(k).unwrap().parse::<f64>().unwrap();
            (f("lower"), f("upper"), f("velocity"))
        });
        out.push(UrdfJoint {
            origin: Isometry3::from_parts(
                Translation3::new(xyz[0], xyz[1], xyz[2]),
                UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            ),
            revolute,
            limits,
        });
        link = child_of(j, "child");
    }
    out
}

/// The TCP and the frames after each revolute joint, by the URDF.
fn urdf_forward(chain: &[UrdfJoint], q: &[f64; DOF]) -> (Vec<Isometry3<f64>>, Isometry3<f64>) {
    let mut t = Isometry3::identity();
    let mut frames = Vec::new();
    let mut k = 0;
    for j in chain {
        t *= j.origin;
        if j.revolute {
            t *= UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q[k]);
            frames.push(t);
            k += 1;
        }
    }
    (frames, t)
}

#[test]
fn the_dh_model_matches_franka_description_on_1000_configurations() {
    let chain = chain();
    assert_eq!(chain.iter().filter(|j| j.revolute).count(), DOF);
    let kin = Kinematics::new(Isometry3::identity(), grasp_in_flange());
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        let mut q = [0.0; DOF];
        for (i, qi) in q.iter_mut().enumerate() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            *qi = PANDA_LIMITS.q_min[i] + u * (PANDA_LIMITS.q_max[i] - PANDA_LIMITS.q_min[i]);
        }
        let (urdf_frames, urdf_tcp) = urdf_forward(&chain, &q);
        let dh_frames = kin.frames(&q);
        for (u, d) in urdf_frames.iter().zip(dh_frames.iter()) {
            worst = worst.max((u.translation.vector - d.translation.vector).norm());
            worst = worst.max(u.rotation.angle_to(&d.rotation));
        }
        let dh_tcp = kin.tool_pose(&q);
        worst = worst.max((urdf_tcp.translation.vector - dh_tcp.translation.vector).norm());
        worst = worst.max(urdf_tcp.rotation.angle_to(&dh_tcp.rotation));
    }
    assert!(worst < 1e-9, "largest difference {worst} (m or rad)");
}

#[test]
fn the_joint_limits_match_franka_description() {
    let limits: Vec<_> = chain().iter().filter_map(|j| j.limits).collect();
    assert_eq!(limits.len(), DOF);
    for (i, (lower, upper, velocity)) in limits.into_iter().enumerate() {
        assert_eq!(lower, PANDA_LIMITS.q_min[i], "joint {}", i + 1);
        assert_eq!(upper, PANDA_LIMITS.q_max[i], "joint {}", i + 1);
        assert_eq!(velocity, PANDA_LIMITS.dq_max[i], "joint {}", i + 1);
    }
}
