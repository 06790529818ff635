//! Forward kinematics and the geometric Jacobian of the Panda from its modified DH table.

use nalgebra::{Isometry3, SMatrix, Translation3, UnitQuaternion, Vector3};

use super::panda::{ModifiedDh, DOF, PANDA_DH, PANDA_FLANGE_D};

/// A joint configuration, rad.
pub type Joints = [f64; DOF];

/// The 6×7 geometric Jacobian: rows linear then angular velocity, world frame.
pub type Jacobian = SMatrix<f64, 6, DOF>;

/// The arm placed in the world with a tool on its flange.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// The base (link 0) in the world.
    pub base: Isometry3<f64>,
    /// The tool frame in the flange frame.
    pub tool: Isometry3<f64>,
}

/// One modified-DH step: frame i in frame i−1.
fn dh_step(row: &ModifiedDh, theta: f64) -> Isometry3<f64> {
    let twist = Isometry3::from_parts(
        Translation3::new(row.a, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row.alpha),
    );
    let joint = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, row.d),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta),
    );
    twist * joint
}

impl Kinematics {
    /// The arm at `base` carrying `tool` (in the flange frame).
    pub fn new(base: Isometry3<f64>, tool: Isometry3<f64>) -> Self {
        Self { base, tool }
    }

    /// The frames of joints 1…7 (each joint turns about its frame's z) and, last, the flange,
    /// in the world.
    pub fn frames(&self, q: &Joints) -> [Isometry3<f64>; DOF + 1] {
        let mut frames = [Isometry3::identity(); DOF + 1];
        let mut t = self.base;
        for (i, row) in PANDA_DH.iter().enumerate() {
            t *= dh_step(row, q[i]);
            frames[i] = t;
        }
        frames[DOF] = t * Translation3::new(0.0, 0.0, PANDA_FLANGE_D);
        frames
    }

    /// The flange in the world.
    pub fn flange(&self, q: &Joints) -> Isometry3<f64> {
        self.frames(q)[DOF]
    }

    /// The tool in the world.
    pub fn tool_pose(&self, q: &Joints) -> Isometry3<f64> {
        self.flange(q) * self.tool
    }

    /// The tool pose and the geometric Jacobian at it: rows 0–2 map joint speeds to the tool
    /// origin's linear velocity, rows 3–5 to the angular velocity, both in the world.
    pub fn tool_pose_and_jacobian(&self, q: &Joints) -> (Isometry3<f64>, Jacobian) {
        let frames = self.frames(q);
        let tool = frames[DOF] * self.tool;
        let p = tool.translation.vector;
        let mut j = Jacobian::zeros();
        for (i, frame) in frames[..DOF].iter().enumerate() {
            let z = frame.rotation * Vector3::z();
            let v = z.cross(&(p - frame.translation.vector));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        (tool, j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::panda::{PANDA_LIMITS, PANDA_READY};
    use nalgebra::Vector6;

    fn arm() -> Kinematics {
        Kinematics::new(Isometry3::identity(), Isometry3::identity())
    }

    /// Franka's documented flange pose at q = 0: 0.088 m forward, 0.926 m up, pointing down.
    #[test]
    fn the_flange_at_zero_is_where_franka_documents_it() {
        let f = arm().flange(&[0.0; DOF]);
        let p = f.translation.vector;
        assert!((p - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-12, "{p}");
        let z = f.rotation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12, "{z}");
        let x = f.rotation * Vector3::x();
        assert!((x - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{x}");
    }

    /// Franka's ready pose with the hand: the TCP 0.307 m forward and 0.487 m up (its
    /// documented `O_T_EE`, to the millimetre), the approach straight down.
    #[test]
    fn the_tcp_in_the_ready_pose_is_where_franka_documents_it() {
        let kin = Kinematics::new(Isometry3::identity(), crate::arm::panda::grasp_in_flange());
        let tcp = kin.tool_pose(&PANDA_READY);
        let p = tcp.translation.vector;
        assert!((p - Vector3::new(0.307, 0.0, 0.487)).norm() < 1e-3, "{p}");
        let z = tcp.rotation * Vector3::z();
        assert!((z + Vector3::z()).norm() < 1e-9, "{z}");
        // The hand's yaw of −π/4 on the flange and q7 = π/4 cancel: the fingers close along y.
        let y = tcp.rotation * Vector3::y();
        assert!((y.abs() - Vector3::y()).norm() < 1e-9, "{y}");
    }

    /// Each column of the Jacobian matches central differences of the tool pose (1e-6).
    #[test]
    fn the_jacobian_matches_finite_differences() {
        let kin = Kinematics::new(
            Isometry3::translation(0.1, -0.5, 0.0),
            crate::arm::panda::camera_in_flange(),
        );
        let mut state = 7u64;
        for _ in 0..50 {
            let mut q = [0.0; DOF];
            for (i, qi) in q.iter_mut().enumerate() {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                *qi = PANDA_LIMITS.q_min[i] + u * (PANDA_LIMITS.q_max[i] - PANDA_LIMITS.q_min[i]);
            }
            let (_, j) = kin.tool_pose_and_jacobian(&q);
            let h = 1e-6;
            for i in 0..DOF {
                let (mut a, mut b) = (q, q);
                a[i] += h;
                b[i] -= h;
                let (pa, pb) = (kin.tool_pose(&a), kin.tool_pose(&b));
                let v = (pa.translation.vector - pb.translation.vector) / (2.0 * h);
                let w = (pa.rotation * pb.rotation.inverse()).scaled_axis() / (2.0 * h);
                let fd = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
                let err = (fd - j.column(i)).amax();
                assert!(err < 1e-6, "joint {i} at {q:?}: {err}");
            }
        }
    }
}
