//! The controller's per-episode state machine: one command per RobotState.
//!
//! - Before the first plan the camera holds still (Idle).
//! - With a plan it explores towards the chosen view (Explore).
//! - When the newest plan is older than `plan_timeout_periods` policy periods of world time it
//!   decelerates to zero within the acceleration limit (SafetyStop, counted once per entry).
//! - When the views reach `max_views` the episode ends as aborted (Aborted, zero twist).
//! - When a released grasp plan has a collision-free grasp with P ≥ P_thr, exploration ends and
//!   the grasp is executed ([`crate::grasping`]: PreGrasp, Approach, Close, Lift, Executed).
//!
//! Every command passes through [`crate::motion::limit`], so none is non-finite or beyond a
//! limit; every clamp, stop and rejected input is counted.

use crate::gate::PlanGate;
use crate::grasping::GraspExecution;
use crate::motion::{decelerate, explore_twist, keep_outside_sphere, limit, Limited, SpeedLimits};
use config::Config;
use nalgebra::Vector3;
use wire::{
    ControllerMemory, ControllerPhase, EpisodeStart, GraspPlan, PlannedGrasp, Pose, RejectKind,
    Rejections, RobotState, ViewPlan, POLICY_SEQ_ANY,
};

/// What the controller takes from a ViewPlan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewTarget {
    /// The chosen view's camera pose.
    pub pose: Pose,
    /// What the views look at.
    pub look_at: [f64; 3],
    /// View sphere radius.
    pub radius: f64,
    /// Views so far in the episode.
    pub view_index: u32,
    /// World time of the plan's frame, ns.
    pub world_time_ns: u64,
}

/// What the controller takes from a GraspPlan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspSummary {
    /// A collision-free grasp was found.
    pub found: bool,
    /// Its probability.
    pub probability: f64,
    /// Its grasp frame in the world.
    pub pose: Pose,
    /// Its planned opening, m.
    pub width: f64,
    /// The frame whose map it was planned on.
    pub map_frame_seq: u64,
}

/// One control step's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Linear velocity, world, m/s.
    pub linear: [f64; 3],
    /// Angular velocity, world, rad/s.
    pub angular: [f64; 3],
    /// Phase.
    pub phase: ControllerPhase,
    /// Views before the grasp decision (all views without one).
    pub views: u32,
    /// Views released after the grasp decision.
    pub execution_views: u32,
    /// The grasp being executed (`decided` = 0 before the decision).
    pub planned_grasp: PlannedGrasp,
    /// Best grasp probability seen.
    pub best_grasp_probability: f64,
    /// Close the gripper with this force per finger now, N.
    pub close_force: Option<f64>,
}

/// The controller of one process; [`Controller::start_episode`] resets it.
pub struct Controller {
    config: config::ControllerConfig,
    timeout_ns: u64,
    control_dt: f64,
    episode: u32,
    centre: Vector3<f64>,
    views: PlanGate<ViewTarget>,
    grasps: PlanGate<GraspSummary>,
    current: Option<ViewTarget>,
    best_probability: f64,
    phase: ControllerPhase,
    threshold: f64,
    grasp_force: f64,
    execution: Option<GraspExecution>,
    /// The executed grasp as planned, and the views when it was decided.
    decision: Option<(PlannedGrasp, u32)>,
    /// Plans up to this frame were released (the newest state's `policy_seq`).
    released_seq: u64,
    /// Counters of this episode.
    pub rejections: Rejections,
    /// On an arm, the transfer into the pre-grasp pose moves at the arm's pace.
    transfer_speeds: Option<SpeedLimits>,
}

impl Controller {
    /// A controller with the run's configuration, before any episode.
    pub fn new(config: &Config) -> Self {
        Self {
            config: config.controller.clone(),
            timeout_ns: (config.controller.plan_timeout_periods * config.policy_period_ns() as f64)
                as u64,
            control_dt: 1.0 / config.clock.control_rate_hz,
            episode: 0,
            centre: Vector3::zeros(),
            views: PlanGate::default(),
            grasps: PlanGate::default(),
            current: None,
            best_probability: 0.0,
            phase: ControllerPhase::Idle,
            threshold: config.grasper.probability_threshold,
            grasp_force: config.physics.finger_force_n,
            execution: None,
            decision: None,
            released_seq: 0,
            rejections: Rejections::default(),
            transfer_speeds: (config.robot.model == config::RobotModel::Panda).then_some(
                SpeedLimits {
                    linear: config.robot.transfer_speed_m_s,
                    angular: config.robot.transfer_angular_speed_rad_s,
                },
            ),
        }
    }

    /// The current episode.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// The phase of the last command.
    pub fn phase(&self) -> ControllerPhase {
        self.phase
    }

    /// Starts an episode.
    pub fn start_episode(&mut self, start: &EpisodeStart) {
        self.episode = start.header.episode;
        self.centre = Vector3::from(core::array::from_fn::<f64, 3, _>(|i| {
            0.5 * (start.target_min[i] + start.target_max[i])
        }));
        self.views.clear();
        self.grasps.clear();
        self.current = None;
        self.best_probability = 0.0;
        self.phase = ControllerPhase::Idle;
        self.execution = None;
        self.decision = None;
        self.released_seq = 0;
        self.rejections = Rejections::default();
    }

    /// True when a view plan and a grasp plan of frame `seq` or later are held.
    pub fn holds_plans_of(&self, seq: u64) -> bool {
        let has = |newest: Option<u64>| newest.is_some_and(|q| q >= seq);
        has(self.views.newest_seq()) && has(self.grasps.newest_seq())
    }

    /// Lockstep: true when `state` releases plans of a frame (its `policy_seq`) that are not
    /// here yet. The sim releases a frame only once it has both plans, so a controller that
    /// has not got them has just been restarted and its subscriptions await the streams'
    /// history; answering now would follow the older plan.
    pub fn awaits_released_plans(&self, state: &RobotState) -> bool {
        let seq = state.policy_seq;
        state.header.episode == self.episode
            && seq != POLICY_SEQ_ANY
            && seq > self.released_seq
            && !self.holds_plans_of(seq)
    }

    /// Everything the controller remembers of the episode (carried in every command).
    pub fn memory(&self) -> ControllerMemory {
        let mut m = ControllerMemory {
            valid: 1,
            phase: self.phase as u32,
            released_seq: self.released_seq,
            best_probability: self.best_probability,
            rejections: self.rejections,
            ..ControllerMemory::default()
        };
        if let Some(v) = &self.current {
            m.has_view = 1;
            m.view_index = v.view_index;
            m.view_pose = v.pose;
            m.view_look_at = v.look_at;
            m.view_radius = v.radius;
            m.view_world_time_ns = v.world_time_ns;
        }
        if let Some((planned, views)) = self.decision {
            m.decision = planned;
            m.decision_views = views;
        }
        if let Some(e) = &self.execution {
            e.remember(&mut m);
        }
        m
    }

    /// Takes up the episode where a predecessor's memory left it (a restarted controller; the
    /// episode must have been started). Plans still to be released come from their streams.
    pub fn resume(&mut self, m: &ControllerMemory) {
        self.phase = ControllerPhase::from_u32(m.phase).unwrap_or(ControllerPhase::Idle);
        self.released_seq = m.released_seq;
        self.best_probability = m.best_probability;
        self.rejections = m.rejections;
        self.current = (m.has_view != 0).then_some(ViewTarget {
            pose: m.view_pose,
            look_at: m.view_look_at,
            radius: m.view_radius,
            view_index: m.view_index,
            world_time_ns: m.view_world_time_ns,
        });
        self.decision = (m.decision.decided != 0).then_some((m.decision, m.decision_views));
        self.execution = GraspExecution::recall(m);
    }

    /// World time of the frame the view plan being followed was computed from (its capture),
    /// if one is followed.
    pub fn plan_frame_time_ns(&self) -> Option<u64> {
        self.current.map(|v| v.world_time_ns)
    }

    /// Offers a view plan; it takes effect once the robot state allows its frame.
    pub fn offer_view(&mut self, plan: &ViewPlan) {
        if plan.header.episode != self.episode {
            self.rejections.reject(RejectKind::WrongEpisode);
            return;
        }
        if let Err(kind) = plan.check() {
            self.rejections.reject(kind);
            return;
        }
        let chosen = plan
            .chosen_view()
            .expect("a checked plan has its chosen view");
        let target = ViewTarget {
            pose: chosen.pose,
            look_at: plan.look_at,
            radius: plan.radius,
            view_index: plan.view_index,
            world_time_ns: plan.header.world_time_ns,
        };
        self.views.push(plan.map_frame_seq, target);
    }

    /// Offers a grasp plan; it takes effect once the robot state allows its frame.
    pub fn offer_grasp(&mut self, plan: &GraspPlan) {
        if plan.header.episode != self.episode {
            self.rejections.reject(RejectKind::WrongEpisode);
            return;
        }
        if let Err(kind) = plan.check() {
            self.rejections.reject(kind);
            return;
        }
        let summary = GraspSummary {
            found: plan.found != 0,
            probability: plan.probability,
            pose: plan.pose,
            width: plan.width,
            map_frame_seq: plan.map_frame_seq,
        };
        self.grasps.push(plan.map_frame_seq, summary);
    }

    fn output(&mut self, limited: Limited, phase: ControllerPhase) -> Command {
        if limited.clamped {
            self.rejections.clamps += 1;
        }
        if phase == ControllerPhase::SafetyStop && self.phase != ControllerPhase::SafetyStop {
            self.rejections.stops += 1;
        }
        self.phase = phase;
        let seen = self.current.map_or(0, |v| v.view_index);
        let (planned_grasp, views) = self.decision.unwrap_or_default();
        let views = if self.decision.is_some() { views } else { seen };
        Command {
            linear: limited.linear.into(),
            angular: limited.angular.into(),
            phase,
            views,
            execution_views: seen - views,
            planned_grasp,
            best_grasp_probability: self.best_probability,
            close_force: None,
        }
    }

    /// The command for one robot state.
    pub fn update(&mut self, state: &RobotState) -> Command {
        let zero = Limited {
            linear: Vector3::zeros(),
            angular: Vector3::zeros(),
            clamped: false,
        };
        if state.header.episode != self.episode {
            self.rejections.reject(RejectKind::WrongEpisode);
            let phase = self.phase;
            return self.output(zero, phase);
        }
        if !state.camera_pose.is_rigid() || !state.twist.iter().all(|v| v.is_finite()) {
            self.rejections.reject(RejectKind::NonFinitePose);
            let phase = self.phase;
            return self.output(zero, phase);
        }
        self.released_seq = state.policy_seq;
        // A plan of a frame the sim has not sent cannot be real.
        let future = self.views.drop_beyond(state.newest_frame_seq)
            + self.grasps.drop_beyond(state.newest_frame_seq);
        for _ in 0..future {
            self.rejections.reject(RejectKind::StaleSequence);
        }
        if let Some((_, v)) = self.views.release(state.policy_seq) {
            self.current = Some(v);
        }
        while let Some((_, g)) = self.grasps.release(state.policy_seq) {
            if g.found {
                self.best_probability = self.best_probability.max(g.probability);
                if self.execution.is_none() && g.probability >= self.threshold {
                    self.execution = Some(GraspExecution::new(g.pose.to_isometry()));
                    let planned = PlannedGrasp {
                        decided: 1,
                        reserved: 0,
                        map_frame_seq: g.map_frame_seq,
                        pose: g.pose,
                        width: g.width,
                        probability: g.probability,
                    };
                    let views = self.current.map_or(0, |v| v.view_index);
                    self.decision = Some((planned, views));
                }
            }
        }
        if self.phase == ControllerPhase::Aborted {
            return self.output(zero, ControllerPhase::Aborted);
        }
        let position = state.camera_pose.translation();
        let measured_linear = Vector3::new(state.twist[0], state.twist[1], state.twist[2]);
        let measured_angular = Vector3::new(state.twist[3], state.twist[4], state.twist[5]);
        let dt = self.control_dt;
        if let Some(execution) = self.execution.as_mut() {
            if !state.hand_pose.is_rigid() {
                self.rejections.reject(RejectKind::NonFinitePose);
                let phase = self.phase;
                return self.output(zero, phase);
            }
            let careful = SpeedLimits::of(&self.config);
            let transfer = self.transfer_speeds.unwrap_or(careful);
            let step = execution.step(
                &state.hand_pose.to_isometry(),
                &state.camera_pose.to_isometry(),
                state.header.world_time_ns as f64 * 1e-9,
                careful.linear,
                transfer.linear,
            );
            let speeds = if step.phase == ControllerPhase::PreGrasp {
                transfer
            } else {
                careful
            };
            let out = limit(
                step.linear,
                step.angular,
                &measured_linear,
                &measured_angular,
                &position,
                dt,
                &self.config,
                speeds,
            );
            let mut cmd = self.output(out, step.phase);
            cmd.close_force = step.close.then_some(self.grasp_force);
            return cmd;
        }
        // Holding still (no plan yet) and the safety stop both decelerate within the limits.
        let stop = decelerate(
            &measured_linear,
            &measured_angular,
            &position,
            dt,
            &self.config,
        );
        let Some(view) = self.current else {
            return self.output(stop, ControllerPhase::Idle);
        };
        if view.view_index >= self.config.max_views {
            return self.output(zero, ControllerPhase::Aborted);
        }
        if state
            .header
            .world_time_ns
            .saturating_sub(view.world_time_ns)
            > self.timeout_ns
        {
            return self.output(stop, ControllerPhase::SafetyStop);
        }
        let rotation = state.camera_pose.to_isometry().rotation;
        let (v, w) = explore_twist(
            &position,
            &rotation,
            &view.pose.translation(),
            &Vector3::from(view.look_at),
            view.radius,
            &self.config,
        );
        let mut out = limit(
            v,
            w,
            &measured_linear,
            &measured_angular,
            &position,
            dt,
            &self.config,
            SpeedLimits::of(&self.config),
        );
        let (linear, pushed) = keep_outside_sphere(
            out.linear,
            &position,
            &Vector3::from(view.look_at),
            view.radius,
            dt,
        );
        out.linear = linear;
        out.clamped |= pushed;
        self.output(out, ControllerPhase::Explore)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use pcag_core::geometry::look_at;
    use wire::{Header, ViewCandidate, MAX_VIEW_CANDIDATES, POLICY_SEQ_ANY};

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

    fn plan(seq: u64, t: u64, view_index: u32, eye: [f64; 3]) -> ViewPlan {
        let mut candidates = [ViewCandidate::default(); MAX_VIEW_CANDIDATES];
        candidates[0].pose =
            Pose::from_isometry(&look_at(&Vector3::from(eye), &Vector3::new(0.0, 0.0, 0.05)));
        ViewPlan {
            header: Header {
                episode: 1,
                seq,
                world_time_ns: t,
                ..Header::default()
            },
            map_frame_seq: seq,
            view_index,
            candidate_count: 1,
            chosen: 0,
            policy: 0,
            look_at: [0.0, 0.0, 0.05],
            radius: 0.35,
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

    fn state(seq: u64, t: u64, policy_seq: u64, eye: [f64; 3], twist: [f64; 6]) -> RobotState {
        RobotState {
            header: Header {
                episode: 1,
                seq,
                world_time_ns: t,
                ..Header::default()
            },
            camera_pose: Pose::from_isometry(&look_at(
                &Vector3::from(eye),
                &Vector3::new(0.0, 0.0, 0.05),
            )),
            twist,
            policy_seq,
            // Every frame these tests plan from was sent.
            newest_frame_seq: 1_000,
            ..RobotState::default()
        }
    }

    #[test]
    fn a_plan_takes_effect_only_once_allowed_and_then_the_camera_moves() {
        let mut c = Controller::new(&Config::default());
        c.start_episode(&start());
        c.offer_view(&plan(3, 0, 1, [0.3, 0.0, 0.3]));
        let held = c.update(&state(1, 0, 2, [0.0, -0.4, 0.4], [0.0; 6]));
        assert_eq!(held.phase, ControllerPhase::Idle);
        assert_eq!(held.linear, [0.0; 3]);
        let moving = c.update(&state(2, 2_000_000, 3, [0.0, -0.4, 0.4], [0.0; 6]));
        assert_eq!(moving.phase, ControllerPhase::Explore);
        assert!(Vector3::from(moving.linear).norm() > 0.0);
    }

    /// A restarted controller whose subscriptions have not yet got the plans that a state
    /// releases waits for them instead of following the older plan; one that holds them, or a
    /// state that releases nothing new, does not wait.
    #[test]
    fn a_state_that_releases_plans_not_yet_here_waits_for_them() {
        let mut c = Controller::new(&Config::default());
        c.start_episode(&start());
        c.offer_view(&plan(1, 0, 1, [0.3, 0.0, 0.3]));
        c.offer_grasp(&GraspPlan {
            header: Header {
                episode: 1,
                seq: 1,
                ..Header::default()
            },
            map_frame_seq: 1,
            ..GraspPlan::default()
        });
        let first = state(1, 0, 1, [0.0, -0.4, 0.4], [0.0; 6]);
        assert!(!c.awaits_released_plans(&first));
        c.update(&first);
        // Frame 3 released: its view plan is here, its grasp plan is not.
        c.offer_view(&plan(3, 200_000_000, 2, [0.0, 0.3, 0.3]));
        let releasing = state(2, 240_000_000, 3, [0.0, -0.4, 0.4], [0.0; 6]);
        assert!(c.awaits_released_plans(&releasing));
        // The same frame still in force, released already: nothing to wait for.
        assert!(!c.awaits_released_plans(&state(2, 2_000_000, 1, [0.0, -0.4, 0.4], [0.0; 6])));
        // Real time releases every plan at once and never waits.
        assert!(!c.awaits_released_plans(&state(2, 2_000_000, POLICY_SEQ_ANY, [0.0; 3], [0.0; 6])));
        c.offer_grasp(&GraspPlan {
            header: Header {
                episode: 1,
                seq: 3,
                ..Header::default()
            },
            map_frame_seq: 3,
            ..GraspPlan::default()
        });
        assert!(!c.awaits_released_plans(&releasing));
        assert_eq!(c.update(&releasing).views, 2);
    }

    #[test]
    fn plans_of_frames_not_sent_yet_are_dropped_and_counted() {
        let mut c = Controller::new(&Config::default());
        c.start_episode(&start());
        c.offer_view(&plan(3, 0, 1, [0.3, 0.0, 0.3]));
        c.offer_view(&plan(900_000, 0, 2, [0.0, 0.3, 0.3]));
        let mut s = state(1, 0, POLICY_SEQ_ANY, [0.0, -0.4, 0.4], [0.0; 6]);
        s.newest_frame_seq = 5;
        let cmd = c.update(&s);
        assert_eq!(c.rejections.count(RejectKind::StaleSequence), 1);
        // The real plan of frame 3 is the one taken.
        assert_eq!(cmd.views, 1);
    }

    #[test]
    fn a_stale_plan_decelerates_to_zero_within_the_acceleration_limit() {
        let cfg = Config::default();
        let mut c = Controller::new(&cfg);
        c.start_episode(&start());
        c.offer_view(&plan(1, 0, 1, [0.3, 0.0, 0.3]));
        let dt = 0.002;
        let mut v = [0.05, 0.0, 0.0, 0.0, 0.0, 0.0];
        let late = (3.0 * 0.2e9) as u64 + 1;
        let mut steps = 0;
        loop {
            let cmd = c.update(&state(
                steps + 1,
                late + steps * 2_000_000,
                u64::MAX,
                [0.0, -0.4, 0.4],
                v,
            ));
            assert_eq!(cmd.phase, ControllerPhase::SafetyStop);
            let dv = (Vector3::from(cmd.linear) - Vector3::new(v[0], v[1], v[2])).norm();
            assert!(dv <= cfg.controller.max_linear_accel_m_s2 * dt + 1e-12);
            v[..3].copy_from_slice(&cmd.linear);
            steps += 1;
            if cmd.linear == [0.0; 3] {
                break;
            }
            assert!(steps < 1000);
        }
        let bound = (0.05 / (cfg.controller.max_linear_accel_m_s2 * dt)).ceil() as u64;
        assert!(steps <= bound + 1, "{steps} steps to stop, bound {bound}");
        assert_eq!(c.rejections.stops, 1);
    }

    #[test]
    fn nan_inputs_give_a_zero_command_and_are_counted() {
        let mut c = Controller::new(&Config::default());
        c.start_episode(&start());
        c.offer_view(&plan(1, 0, 1, [0.3, 0.0, 0.3]));
        let mut s = state(1, 0, u64::MAX, [0.0, -0.4, 0.4], [0.0; 6]);
        s.camera_pose.position[0] = f64::NAN;
        let cmd = c.update(&s);
        assert_eq!(cmd.linear, [0.0; 3]);
        assert_eq!(cmd.angular, [0.0; 3]);
        assert_eq!(c.rejections.count(RejectKind::NonFinitePose), 1);
    }

    #[test]
    fn max_views_ends_the_episode_as_aborted() {
        let mut cfg = Config::default();
        cfg.controller.max_views = 2;
        let mut c = Controller::new(&cfg);
        c.start_episode(&start());
        c.offer_view(&plan(1, 0, 2, [0.3, 0.0, 0.3]));
        let cmd = c.update(&state(1, 0, u64::MAX, [0.0, -0.4, 0.4], [0.0; 6]));
        assert_eq!(cmd.phase, ControllerPhase::Aborted);
        assert_eq!(cmd.views, 2);
    }

    /// A controller restored from the memory of its predecessor's last reply answers every
    /// following state exactly as the predecessor does, in exploration and through every stage
    /// of a grasp execution.
    #[test]
    fn a_controller_resumed_from_memory_gives_the_same_commands() {
        let mut c = Controller::new(&Config::default());
        c.start_episode(&start());
        c.offer_view(&plan(1, 0, 1, [0.3, 0.0, 0.3]));
        let grasp = GraspPlan {
            header: Header {
                episode: 1,
                seq: 300,
                ..Header::default()
            },
            map_frame_seq: 300,
            found: 1,
            pose: Pose::from_isometry(&Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.05),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            )),
            width: 0.04,
            probability: 0.99,
            ..GraspPlan::default()
        };
        c.offer_grasp(&grasp);
        let mount = Isometry3::from_parts(
            Translation3::from(Vector3::from(pcag_core::hand::HAND_IN_CAMERA)),
            UnitQuaternion::identity(),
        );
        let mut camera = look_at(&Vector3::new(0.0, -0.4, 0.4), &Vector3::new(0.0, 0.0, 0.05));
        let mut twist = [0.0; 6];
        let dt = 0.002;
        let mut phases = std::collections::BTreeSet::new();
        for k in 1..15_000u64 {
            let t = k * 2_000_000;
            // The grasp plan is released after 300 steps of exploration.
            let policy_seq = if k < 300 { 1 } else { 300 };
            let mut s = state(k, t, policy_seq, [0.0; 3], twist);
            s.camera_pose = Pose::from_isometry(&camera);
            s.hand_pose = Pose::from_isometry(&(camera * mount));
            let memory = c.memory();
            let mut resumed = Controller::new(&Config::default());
            resumed.start_episode(&start());
            // The plans' history hands a restarted controller the newest plans, released
            // (consumed already) or not: taking one up again must change nothing.
            resumed.offer_view(&plan(1, 0, 1, [0.3, 0.0, 0.3]));
            resumed.offer_grasp(&grasp);
            resumed.resume(&memory);
            let expected = c.update(&s);
            assert_eq!(resumed.update(&s), expected, "step {k}");
            assert_eq!(resumed.memory(), c.memory(), "step {k}");
            phases.insert(expected.phase as u32);
            let (v, w) = (
                Vector3::from(expected.linear),
                Vector3::from(expected.angular),
            );
            camera = Isometry3::from_parts(
                Translation3::from(camera.translation.vector + v * dt),
                UnitQuaternion::from_scaled_axis(w * dt) * camera.rotation,
            );
            twist = [v.x, v.y, v.z, w.x, w.y, w.z];
        }
        for phase in [
            ControllerPhase::Explore,
            ControllerPhase::PreGrasp,
            ControllerPhase::Approach,
            ControllerPhase::Close,
            ControllerPhase::Lift,
            ControllerPhase::Executed,
        ] {
            assert!(
                phases.contains(&(phase as u32)),
                "{phase:?} never reached: {phases:?}"
            );
        }
    }
}
