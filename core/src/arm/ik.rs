//! Differential inverse kinematics: a Cartesian twist of the tool becomes joint speeds.
//!
//! Damped least squares, `dq = Jᵀ (J Jᵀ + λ² I)⁻¹ v`, with λ growing as the manipulability
//! `w = √det(J Jᵀ)` falls below a threshold (Nakamura & Hanafusa's rule), plus a secondary task
//! in the null space that draws every joint toward the middle of its range. The achieved twist
//! keeps the commanded direction: a joint the twist would drive past its speed or position
//! bounds is held at the bound while the other six take over the whole twist (saturation in the
//! null space, for the arm's one joint of redundancy); beyond that the task is scaled by the
//! largest factor the bounds allow, never clipped joint by joint, and the null-space part by
//! what room is left. The 6×6 solve runs in faer, on
//! buffers allocated once; [`Backend::Nalgebra`] does the same with nalgebra's fixed-size
//! Cholesky, for comparison.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use nalgebra::{Matrix6, Matrix6x2, SVector, Vector6};

use super::kinematics::{Jacobian, Joints, Kinematics};
use super::panda::{JointLimits, DOF};

/// Tuning of the differential IK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkConfig {
    /// Largest damping λ, reached at zero manipulability (m, rad mixed, as J).
    pub damping_max: f64,
    /// Below this manipulability the damping grows.
    pub manipulability_threshold: f64,
    /// Gain of the pull toward mid-range, 1/s.
    pub null_gain: f64,
    /// Fraction of each joint's speed limit the command may use.
    pub speed_margin: f64,
    /// Fraction of each joint's acceleration limit the command may use.
    pub accel_margin: f64,
    /// Distance kept from each position limit, rad.
    pub position_margin: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            damping_max: 0.05,
            manipulability_threshold: 0.02,
            null_gain: 0.5,
            speed_margin: 0.9,
            accel_margin: 0.9,
            position_margin: 0.05,
        }
    }
}

/// Share of the usable acceleration that the speed bounds near a position limit plan to brake
/// with (the rest is slack for a blend that holds a joint back).
const BRAKING_SHARE: f64 = 0.5;

/// Which linear algebra solves the damped system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// faer's in-place Cholesky on preallocated buffers (the design's choice).
    Faer,
    /// nalgebra's fixed-size Cholesky.
    Nalgebra,
}

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkStep {
    /// Joint speeds to command, rad/s.
    pub dq: Joints,
    /// Fraction of the commanded twist achieved (1 = all of it).
    pub task_scale: f64,
    /// Fraction of the null-space motion kept.
    pub null_scale: f64,
    /// Fraction of the way from the previous command to the scaled one (below 1 when the
    /// acceleration or jerk limits bind).
    pub accel_blend: f64,
    /// No single blend met the acceleration and jerk limits (the previous acceleration cannot
    /// change fast enough), so each joint's change was rate-limited on its own: the twist's
    /// direction is then kept only approximately, for a cycle or a few.
    pub rate_limited: bool,
    /// Manipulability √det(J Jᵀ) at this configuration.
    pub manipulability: f64,
    /// Damping used.
    pub damping: f64,
}

/// The previous command as the robot applied it: speeds and the acceleration that reached them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointMotion {
    /// Joint speeds, rad/s.
    pub dq: Joints,
    /// Joint accelerations, rad/s².
    pub ddq: Joints,
}

impl JointMotion {
    /// At rest.
    pub const REST: JointMotion = JointMotion {
        dq: [0.0; DOF],
        ddq: [0.0; DOF],
    };

    /// The motion after commanding `dq` for `dt` seconds from this one.
    pub fn then(&self, dq: Joints, dt: f64) -> JointMotion {
        let mut ddq = [0.0; DOF];
        for i in 0..DOF {
            ddq[i] = (dq[i] - self.dq[i]) / dt;
        }
        JointMotion { dq, ddq }
    }
}

/// Differential IK for one arm; holds its buffers, so a step allocates nothing.
pub struct DifferentialIk {
    kinematics: Kinematics,
    limits: JointLimits,
    config: IkConfig,
    backend: Backend,
    j: Mat<f64>,
    a: Mat<f64>,
    rhs: Mat<f64>,
    scratch: MemBuffer,
}

impl DifferentialIk {
    /// IK for `kinematics` within `limits`.
    pub fn new(kinematics: Kinematics, limits: JointLimits, config: IkConfig) -> Self {
        let req = llt::factor::cholesky_in_place_scratch::<f64>(6, Par::Seq, Default::default())
            .or(llt::solve::solve_in_place_scratch::<f64>(6, 2, Par::Seq));
        Self {
            kinematics,
            limits,
            config,
            backend: Backend::Faer,
            j: Mat::zeros(6, DOF),
            a: Mat::zeros(6, 6),
            rhs: Mat::zeros(6, 2),
            scratch: MemBuffer::new(req),
        }
    }

    /// The same IK solved with `backend`.
    pub fn with_backend(mut self, backend: Backend) -> Self {
        self.backend = backend;
        self
    }

    /// The arm.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The limits enforced.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// Joint speeds for the tool twist `twist` (linear then angular, world) at `q`, given the
    /// previous command `prev` and the control period `dt` (s).
    pub fn step(
        &mut self,
        q: &Joints,
        prev: &JointMotion,
        twist: &Vector6<f64>,
        dt: f64,
    ) -> IkStep {
        let (_, j) = self.kinematics.tool_pose_and_jacobian(q);
        let null_pull = self.null_pull(q);
        let w = self.manipulability(&j);
        let c = &self.config;
        let damping = if w < c.manipulability_threshold {
            let r = w / c.manipulability_threshold;
            c.damping_max * (1.0 - r * r).sqrt()
        } else {
            0.0
        };
        // λ² never below 1e-9 keeps the system positive definite at an exact singularity.
        let lambda2 = (damping * damping).max(1e-9);
        let (lo, hi) = self.bounds(q, dt);
        let pull = SVector::<f64, DOF>::from(null_pull);
        // Saturation in the null space (Flacco, De Luca & Khatib 2012), for the one joint of
        // redundancy: a joint the task would drive past its bounds is held at the bound and the
        // other six take over the whole twist.
        let mut jw = j;
        let mut held = SVector::<f64, DOF>::zeros();
        let mut active = [true; DOF];
        let (task, null) = loop {
            let mut pull_w = pull;
            for (i, a) in active.iter().enumerate() {
                if !a {
                    pull_w[i] = 0.0;
                }
            }
            let mut rhs = Matrix6x2::zeros();
            rhs.set_column(0, &(twist - j * held));
            rhs.set_column(1, &(jw * pull_w));
            let x = self.solve(&jw, lambda2, &rhs);
            let task: Joints = (held + jw.transpose() * x.column(0)).into();
            let null: Joints = (pull_w - jw.transpose() * x.column(1)).into();
            let saturated = active.iter().filter(|a| !**a).count();
            let worst = (0..DOF)
                .filter(|&i| active[i])
                .map(|i| (i, (task[i] - hi[i]).max(lo[i] - task[i])))
                .filter(|(_, over)| *over > 0.0)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            match worst {
                Some((i, _)) if saturated < DOF - 6 => {
                    active[i] = false;
                    held[i] = task[i].clamp(lo[i], hi[i]);
                    jw.column_mut(i).fill(0.0);
                }
                _ => break (task, null),
            }
        };
        let task_scale = largest_scale(&[0.0; DOF], &task, &lo, &hi);
        let mut base = [0.0; DOF];
        for i in 0..DOF {
            base[i] = task_scale * task[i];
        }
        let null_scale = largest_scale(&base, &null, &lo, &hi);
        let mut dq = [0.0; DOF];
        for i in 0..DOF {
            dq[i] = base[i] + null_scale * null[i];
        }
        let windows = self.accel_windows(prev, dt);
        let (accel_blend, mut rate_limited) = blend_within_accel(prev, &windows, &mut dq, dt);
        rate_limited |= brake_before_the_limits(prev, &windows, &lo, &hi, &mut dq, dt);
        IkStep {
            dq,
            task_scale,
            null_scale,
            accel_blend,
            rate_limited,
            manipulability: w,
            damping,
        }
    }

    /// √det(J Jᵀ), from the Cholesky factor of J Jᵀ (0 where it is singular).
    fn manipulability(&mut self, j: &Jacobian) -> f64 {
        let jjt = j * j.transpose();
        match jjt.cholesky() {
            Some(l) => l.l_dirty().diagonal().iter().product::<f64>().abs(),
            None => 0.0,
        }
    }

    /// (J Jᵀ + λ² I)⁻¹ rhs.
    fn solve(&mut self, j: &Jacobian, lambda2: f64, rhs: &Matrix6x2<f64>) -> Matrix6x2<f64> {
        match self.backend {
            Backend::Nalgebra => {
                let a = j * j.transpose() + Matrix6::identity() * lambda2;
                match a.cholesky() {
                    Some(l) => l.solve(rhs),
                    None => Matrix6x2::zeros(),
                }
            }
            Backend::Faer => self.solve_faer(j, lambda2, rhs),
        }
    }

    fn solve_faer(&mut self, j: &Jacobian, lambda2: f64, rhs: &Matrix6x2<f64>) -> Matrix6x2<f64> {
        for r in 0..6 {
            for c in 0..DOF {
                self.j[(r, c)] = j[(r, c)];
            }
            for c in 0..2 {
                self.rhs[(r, c)] = rhs[(r, c)];
            }
        }
        matmul(
            self.a.as_mut(),
            Accum::Replace,
            self.j.as_ref(),
            self.j.transpose(),
            1.0,
            Par::Seq,
        );
        for i in 0..6 {
            self.a[(i, i)] += lambda2;
        }
        let stack = MemStack::new(&mut self.scratch);
        if llt::factor::cholesky_in_place(
            self.a.as_mut(),
            Default::default(),
            Par::Seq,
            stack,
            Default::default(),
        )
        .is_err()
        {
            return Matrix6x2::zeros();
        }
        llt::solve::solve_in_place(self.a.as_ref(), self.rhs.as_mut(), Par::Seq, stack);
        Matrix6x2::from_fn(|r, c| self.rhs[(r, c)])
    }

    /// The secondary task: toward each joint's mid-range, rad/s.
    fn null_pull(&self, q: &Joints) -> Joints {
        let mut pull = [0.0; DOF];
        for i in 0..DOF {
            let mid = 0.5 * (self.limits.q_min[i] + self.limits.q_max[i]);
            pull[i] = -self.config.null_gain * (q[i] - mid);
        }
        pull
    }

    /// Per-joint speed bounds at `q`: the speed limit with its margin, and toward each position
    /// limit no faster than the joint can brake before the margin.
    fn bounds(&self, q: &Joints, dt: f64) -> (Joints, Joints) {
        let (l, c) = (&self.limits, &self.config);
        let mut lo = [0.0; DOF];
        let mut hi = [0.0; DOF];
        for i in 0..DOF {
            let v = c.speed_margin * l.dq_max[i];
            // Braking is planned at half the acceleration the command may use, so a blend that
            // other joints slow down still stops this one before its margin.
            let a = BRAKING_SHARE * c.accel_margin * l.ddq_max[i];
            let up = (l.q_max[i] - c.position_margin - q[i]).max(0.0);
            let down = (q[i] - l.q_min[i] - c.position_margin).max(0.0);
            hi[i] = v.min((2.0 * a * up).sqrt()).min(up / dt);
            lo[i] = -v.min((2.0 * a * down).sqrt()).min(down / dt);
        }
        (lo, hi)
    }

    /// Each joint's window of accelerations for the next command, rad/s²: within the
    /// acceleration limit, and within the jerk limit of `prev.ddq` over `dt`.
    fn accel_windows(&self, prev: &JointMotion, dt: f64) -> [(f64, f64); DOF] {
        let (l, c) = (&self.limits, &self.config);
        let mut windows = [(0.0, 0.0); DOF];
        for (i, w) in windows.iter_mut().enumerate() {
            let a = c.accel_margin * l.ddq_max[i];
            let jerk_step = c.accel_margin * l.dddq_max[i] * dt;
            *w = (
                (-a).max(prev.ddq[i] - jerk_step),
                a.min(prev.ddq[i] + jerk_step),
            );
        }
        windows
    }
}

/// Moves `dq` back toward `prev.dq` by the one factor β that keeps every joint's acceleration
/// within its window (see [`DifferentialIk::accel_windows`]) over `dt`; returns β and whether no
/// single β could, so that each joint was rate-limited alone.
fn blend_within_accel(
    prev: &JointMotion,
    windows: &[(f64, f64); DOF],
    dq: &mut Joints,
    dt: f64,
) -> (f64, bool) {
    let (mut lo_beta, mut hi_beta) = (0.0f64, 1.0f64);
    for i in 0..DOF {
        let (lo, hi) = windows[i];
        let rate = (dq[i] - prev.dq[i]) / dt;
        if rate > 0.0 {
            lo_beta = lo_beta.max(lo / rate);
            hi_beta = hi_beta.min(hi / rate);
        } else if rate < 0.0 {
            lo_beta = lo_beta.max(hi / rate);
            hi_beta = hi_beta.min(lo / rate);
        } else if lo > 0.0 || hi < 0.0 {
            hi_beta = -1.0;
        }
    }
    if lo_beta <= hi_beta {
        let beta = hi_beta;
        if beta < 1.0 {
            for (p, next) in prev.dq.iter().zip(dq.iter_mut()) {
                *next = p + beta * (*next - p);
            }
        }
        return (beta, false);
    }
    for i in 0..DOF {
        dq[i] = toward(prev.dq[i], dq[i], windows[i], dt);
    }
    (0.0, true)
}

/// The last guard of the position limits: a joint whose command (after the blend) would still
/// run past its braking bound `lo`/`hi` is braked on its own, as hard as its acceleration
/// window allows. True when one was.
fn brake_before_the_limits(
    prev: &JointMotion,
    windows: &[(f64, f64); DOF],
    lo: &Joints,
    hi: &Joints,
    dq: &mut Joints,
    dt: f64,
) -> bool {
    let mut braked = false;
    for i in 0..DOF {
        let target = dq[i].clamp(lo[i], hi[i]);
        if target != dq[i] {
            dq[i] = toward(prev.dq[i], target, windows[i], dt);
            braked = true;
        }
    }
    braked
}

/// The speed after `dt` from `from` toward `to` with an acceleration within `window`.
fn toward(from: f64, to: f64, window: (f64, f64), dt: f64) -> f64 {
    from + ((to - from) / dt).clamp(window.0, window.1) * dt
}

/// The largest s ∈ [0, 1] with `base + s·dir` within [lo, hi] in every joint (`base` itself
/// within them); 0 where a joint is outside already and `dir` does not bring it back.
fn largest_scale(base: &Joints, dir: &Joints, lo: &Joints, hi: &Joints) -> f64 {
    let mut s: f64 = 1.0;
    for i in 0..DOF {
        let d = dir[i];
        if d > 0.0 {
            s = s.min(((hi[i] - base[i]) / d).max(0.0));
        } else if d < 0.0 {
            s = s.min(((lo[i] - base[i]) / d).max(0.0));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::panda::{camera_in_flange, PANDA_LIMITS, PANDA_READY};
    use nalgebra::Isometry3;

    struct Rng(u64);
    impl Rng {
        fn unit(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn within(&mut self, lo: f64, hi: f64) -> f64 {
            lo + self.unit() * (hi - lo)
        }
        /// A configuration inside the limits (and their margins).
        fn joints(&mut self) -> Joints {
            let mut q = [0.0; DOF];
            for (i, qi) in q.iter_mut().enumerate() {
                let m = IkConfig::default().position_margin;
                *qi = self.within(PANDA_LIMITS.q_min[i] + m, PANDA_LIMITS.q_max[i] - m);
            }
            q
        }
        fn twist(&mut self, linear: f64, angular: f64) -> Vector6<f64> {
            let v = nalgebra::Vector3::from_fn(|_, _| self.within(-1.0, 1.0)).normalize();
            let w = nalgebra::Vector3::from_fn(|_, _| self.within(-1.0, 1.0)).normalize();
            let (v, w) = (v * linear, w * angular);
            Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
        }
    }

    fn ik() -> DifferentialIk {
        DifferentialIk::new(
            Kinematics::new(Isometry3::identity(), camera_in_flange()),
            PANDA_LIMITS,
            IkConfig::default(),
        )
    }

    fn assert_within_limits(q: &Joints, prev: &JointMotion, dq: &Joints, dt: f64) {
        let l = PANDA_LIMITS;
        for i in 0..DOF {
            assert!(dq[i].is_finite(), "joint {i}: {dq:?}");
            assert!(dq[i].abs() <= l.dq_max[i] + 1e-12, "speed {i}: {dq:?}");
            let accel = (dq[i] - prev.dq[i]) / dt;
            assert!(
                accel.abs() <= l.ddq_max[i] * (1.0 + 1e-9),
                "accel {i}: {accel}"
            );
            let jerk = (accel - prev.ddq[i]).abs() / dt;
            assert!(jerk <= l.dddq_max[i] * (1.0 + 1e-9), "jerk {i}: {jerk}");
            let next = q[i] + dq[i] * dt;
            assert!(
                next <= l.q_max[i] && next >= l.q_min[i],
                "position {i}: {next}"
            );
        }
    }

    /// Random configurations and twists, from rest and from a previous command: every limit
    /// holds, and where the arm is well-conditioned the achieved twist has the commanded
    /// direction and, unscaled, its size.
    #[test]
    fn every_limit_holds_and_the_twist_keeps_its_direction() {
        let mut ik = ik();
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let dt = 0.001;
        let mut directed = 0;
        for _ in 0..2000 {
            let q = rng.joints();
            let (linear, angular) = (rng.within(0.0, 0.6), rng.within(0.0, 2.0));
            let twist = rng.twist(linear, angular);
            // A previous command in the same direction, so that acceleration does not bind.
            let mut prev = JointMotion::REST;
            for _ in 0..400 {
                let step = ik.step(&q, &prev, &twist, dt);
                assert_within_limits(&q, &prev, &step.dq, dt);
                prev = prev.then(step.dq, dt);
            }
            let step = ik.step(&q, &prev, &twist, dt);
            assert_within_limits(&q, &prev, &step.dq, dt);
            let (_, j) = ik.kinematics().tool_pose_and_jacobian(&q);
            let achieved = j * SVector::<f64, DOF>::from(step.dq);
            if step.manipulability > 2.0 * IkConfig::default().manipulability_threshold
                && step.accel_blend == 1.0
                && !step.rate_limited
                && twist.norm() > 1e-3
            {
                let wanted = twist * step.task_scale;
                let err = (achieved - wanted).norm() / twist.norm();
                assert!(err < 1e-4, "tracking error {err} at {q:?}");
                directed += 1;
            }
        }
        assert!(directed > 600, "only {directed} well-conditioned cases");
    }

    /// At the elbow's and the wrist's singularities and near them: finite joint speeds within
    /// the limits, whatever the twist.
    #[test]
    fn at_and_near_a_singularity_the_command_stays_finite_and_bounded() {
        let mut ik = ik();
        let mut rng = Rng(99);
        let dt = 0.002;
        // q4 at its upper limit stretches the elbow; q6 = 0 aligns the wrist's axes 5 and 7.
        let singular = [
            [0.0, 0.0, 0.0, PANDA_LIMITS.q_max[3], 0.0, 0.0, 0.0],
            [0.0, 0.3, 0.0, -1.5, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, -0.08, 0.0, 1.0, 0.0],
        ];
        let mut damped = 0;
        for base in singular {
            for k in 0..200 {
                let mut q = base;
                for (i, qi) in q.iter_mut().enumerate() {
                    let jitter = if k == 0 { 0.0 } else { rng.within(-1e-3, 1e-3) };
                    *qi = (*qi + jitter).clamp(PANDA_LIMITS.q_min[i], PANDA_LIMITS.q_max[i]);
                }
                let twist = rng.twist(1.0, 2.5);
                let step = ik.step(&q, &JointMotion::REST, &twist, dt);
                assert!(step.dq.iter().all(|v| v.is_finite()), "{q:?}");
                assert_within_limits(&q, &JointMotion::REST, &step.dq, dt);
                if step.damping > 0.0 {
                    damped += 1;
                }
            }
        }
        assert!(damped > 0, "no singular case was damped");
    }

    /// A joint pressed against its limit by the twist: no step carries it past the limit.
    #[test]
    fn a_joint_at_its_limit_is_not_pushed_past_it() {
        let mut ik = ik();
        let mut q = PANDA_READY;
        let dt = 0.001;
        let mut prev = JointMotion::REST;
        // Straight down and far: the elbow (joint 4) runs into its upper limit.
        let twist = Vector6::new(0.0, 0.0, -0.3, 0.0, 0.0, 0.0);
        for _ in 0..5000 {
            let step = ik.step(&q, &prev, &twist, dt);
            assert_within_limits(&q, &prev, &step.dq, dt);
            for (qi, dqi) in q.iter_mut().zip(step.dq) {
                *qi += dqi * dt;
            }
            prev = prev.then(step.dq, dt);
        }
    }

    /// The wrist (joint 7) at its bound, a twist that turns it further: the wrist is held and
    /// the other joints give the whole twist.
    #[test]
    fn a_joint_at_its_bound_is_held_while_the_others_give_the_whole_twist() {
        let mut ik = ik();
        let mut q = PANDA_READY;
        q[6] = PANDA_LIMITS.q_max[6] - IkConfig::default().position_margin;
        let (_, j) = ik.kinematics().tool_pose_and_jacobian(&q);
        // Turning about the wrist's own axis (the flange z) would need joint 7 alone.
        let axis = j.fixed_view::<3, 1>(3, 6).into_owned();
        let twist = Vector6::new(0.01, 0.0, 0.0, axis.x * 0.2, axis.y * 0.2, axis.z * 0.2);
        let dt = 0.001;
        let mut prev = JointMotion::REST;
        let mut step = ik.step(&q, &prev, &twist, dt);
        for _ in 0..300 {
            step = ik.step(&q, &prev, &twist, dt);
            prev = prev.then(step.dq, dt);
        }
        assert!(step.dq[6] <= 1e-12, "the wrist moved on: {:?}", step.dq);
        assert_eq!(step.task_scale, 1.0, "{step:?}");
        let achieved = j * SVector::<f64, DOF>::from(step.dq);
        assert!(
            (achieved - twist).norm() / twist.norm() < 1e-3,
            "{achieved} vs {twist}"
        );
    }

    /// Twists that jump every 20 ms (so the acceleration blend holds every joint back) drive
    /// the arm about for 20 s: no joint ever reaches its hard limit.
    #[test]
    fn jumping_twists_never_carry_a_joint_to_its_hard_limit() {
        let mut ik = ik();
        let mut rng = Rng(77);
        let dt = 0.002;
        let mut q = PANDA_READY;
        q[6] = 2.6;
        let mut prev = JointMotion::REST;
        let mut twist = rng.twist(0.3, 1.5);
        for k in 0..10_000 {
            if k % 10 == 0 {
                twist = rng.twist(0.3, 1.5);
            }
            let step = ik.step(&q, &prev, &twist, dt);
            assert_within_limits(&q, &prev, &step.dq, dt);
            for (qi, dqi) in q.iter_mut().zip(step.dq) {
                *qi += dqi * dt;
            }
            for (i, qi) in q.iter().enumerate() {
                assert!(
                    *qi < PANDA_LIMITS.q_max[i] && *qi > PANDA_LIMITS.q_min[i],
                    "joint {i} at {qi} after {k} steps"
                );
            }
            prev = prev.then(step.dq, dt);
        }
    }

    #[test]
    fn faer_and_nalgebra_give_the_same_command() {
        let mut a = ik();
        let mut b = ik().with_backend(Backend::Nalgebra);
        let mut rng = Rng(5);
        for _ in 0..500 {
            let q = rng.joints();
            let twist = rng.twist(0.3, 1.0);
            let (x, y) = (
                a.step(&q, &JointMotion::REST, &twist, 0.002),
                b.step(&q, &JointMotion::REST, &twist, 0.002),
            );
            for i in 0..DOF {
                assert!((x.dq[i] - y.dq[i]).abs() < 1e-9, "{:?} {:?}", x.dq, y.dq);
            }
        }
    }
}
