//! Every wire type is laid out without padding: each field starts where the previous one
//! ended and the size is the sum of the fields, so that no uninitialised bytes cross a process
//! boundary and both ends agree on every offset.

use super::*;
use crate::grid::{Voxel, VoxelBlock, BLOCK_VOXELS, MAX_BLOCKS};
use crate::truncated::{TruncatedBlocks, TRUNCATED_WORDS};
use crate::Pose;
use core::mem::{align_of, offset_of, size_of};

macro_rules! assert_packed {
    ($ty:ty { $($field:ident : $fty:ty),+ $(,)? }) => {{
        let mut expected = 0usize;
        $(
            assert_eq!(
                offset_of!($ty, $field), expected,
                "{}::{} starts at {} instead of {} (padding before it)",
                stringify!($ty), stringify!($field), offset_of!($ty, $field), expected
            );
            expected += size_of::<$fty>();
        )+
        assert_eq!(size_of::<$ty>(), expected, "{} has trailing padding", stringify!($ty));
        size_of::<$ty>()
    }};
}

#[test]
fn small_building_blocks_have_no_padding() {
    assert_eq!(
        assert_packed!(Header {
            episode: u32,
            reserved: u32,
            seq: u64,
            world_time_ns: u64,
            sent_mono_ns: u64
        }),
        32
    );
    assert_eq!(
        assert_packed!(Pose {
            position: [f64; 3],
            orientation_xyzw: [f64; 4]
        }),
        56
    );
    assert_eq!(
        assert_packed!(Intrinsics {
            fx: f64,
            fy: f64,
            cx: f64,
            cy: f64
        }),
        32
    );
    assert_eq!(
        assert_packed!(Voxel {
            mu: f32,
            weight: f32,
            tau2: f32,
            v: f32
        }),
        16
    );
    assert_eq!(size_of::<VoxelBlock>(), BLOCK_VOXELS * 16);
    assert_eq!(
        assert_packed!(Rejections {
            counts: [u64; REJECT_KINDS],
            invalid_pixels: u64,
            clamps: u64,
            stops: u64,
            timeouts: u64
        }),
        96
    );
    assert!(RejectKind::ALL.len() <= REJECT_KINDS);
    assert!(crate::services::ALL_STREAMS.len() <= STATUS_STREAMS);
}

#[test]
fn depth_frame_layout() {
    let size = assert_packed!(DepthFrame {
        header: Header,
        width: u32,
        height: u32,
        intrinsics: Intrinsics,
        depth: [f32; DEPTH_MAX_PIXELS],
    });
    let _ = assert_packed!(ArmJoints {
        valid: u32,
        reserved: u32,
        q: [f64; ARM_JOINTS],
    });
    assert_eq!(size, 32 + 8 + 32 + 640 * 480 * 4);
    assert_eq!(align_of::<DepthFrame>(), 8);
}

#[test]
fn map_snapshot_layout_holds_80_cubed_voxels_in_blocks() {
    let _ = assert_packed!(MapGeometry {
        origin: [f64; 3],
        voxel_size: f64,
        truncation: f64,
        side: u32,
        reserved: u32,
        target_min: [f64; 3],
        target_max: [f64; 3],
    });
    let size = assert_packed!(MapSnapshot {
        header: Header,
        frame_seq: u64,
        frames_integrated: u64,
        update_index: u32,
        reserved: u32,
        camera_pose: Pose,
        camera_joints: ArmJoints,
        geometry: MapGeometry,
        rejections: Rejections,
        truncated: TruncatedBlocks,
        blocks: [VoxelBlock; MAX_BLOCKS],
    });
    let _ = assert_packed!(TruncatedBlocks {
        complete: u32,
        reserved: u32,
        bits: [u64; TRUNCATED_WORDS],
    });
    const { assert!(MAX_BLOCKS * BLOCK_VOXELS >= 80 * 80 * 80) };
    assert!(size > 8_192_000 && size < 8_200_000, "size {size}");
    assert_eq!(align_of::<MapSnapshot>(), 8);
}

#[test]
fn control_messages_layout() {
    let _ = assert_packed!(RobotState {
        header: Header,
        camera_pose: Pose,
        hand_pose: Pose,
        twist: [f64; 6],
        gripper_opening: f64,
        policy_seq: u64,
        controller_memory: ControllerMemory,
        joints: JointState,
        newest_frame_seq: u64,
    });
    let _ = assert_packed!(JointState {
        valid: u32,
        protective_stop: u32,
        cycle: u64,
        q: [f64; ARM_JOINTS],
        dq: [f64; ARM_JOINTS],
        ddq: [f64; ARM_JOINTS],
    });
    let _ = assert_packed!(JointCommand {
        valid: u32,
        rate_limited: u32,
        cycle: u64,
        dq: [f64; ARM_JOINTS],
        task_scale: f64,
    });
    let _ = assert_packed!(ControllerMemory {
        valid: u32,
        phase: u32,
        released_seq: u64,
        has_view: u32,
        view_index: u32,
        view_pose: Pose,
        view_look_at: [f64; 3],
        view_radius: f64,
        view_world_time_ns: u64,
        best_probability: f64,
        decision: PlannedGrasp,
        decision_views: u32,
        execution_stage: u32,
        execution_grasp: Pose,
        has_stage_start: u32,
        has_transfer_start: u32,
        stage_start_s: f64,
        transfer_start: Pose,
        rejections: Rejections,
    });
    let _ = assert_packed!(TwistCmd {
        header: Header,
        reply_to_seq: u64,
        linear: [f64; 3],
        angular: [f64; 3],
        phase: u32,
        views: u32,
        execution_views: u32,
        reserved: u32,
        best_grasp_probability: f64,
        planned_grasp: PlannedGrasp,
        rejections: Rejections,
        memory: ControllerMemory,
        joints: JointCommand,
    });
    let _ = assert_packed!(PlannedGrasp {
        decided: u32,
        reserved: u32,
        map_frame_seq: u64,
        pose: Pose,
        width: f64,
        probability: f64
    });
    let _ = assert_packed!(GripperCmd {
        header: Header,
        action: u32,
        reserved: u32,
        width: f64,
        force: f64
    });
    let _ = assert_packed!(ResumeRequest {
        header: Header,
        nonce: u64
    });
}

#[test]
fn plan_messages_layout() {
    let _ = assert_packed!(ViewCandidate {
        pose: Pose,
        gain: f64,
        cost: f64,
        utility: f64
    });
    let _ = assert_packed!(ViewPlan {
        header: Header,
        map_frame_seq: u64,
        view_index: u32,
        candidate_count: u32,
        chosen: u32,
        policy: u32,
        look_at: [f64; 3],
        radius: f64,
        camera_pose: Pose,
        box_entropy: f64,
        rays: u32,
        voxels: u32,
        unreachable: u32,
        reserved: u32,
        rejections: Rejections,
        map_rejections: Rejections,
        candidates: [ViewCandidate; MAX_VIEW_CANDIDATES],
    });
    let _ = assert_packed!(GraspPlan {
        header: Header,
        map_frame_seq: u64,
        found: u32,
        unreachable: u32,
        pose: Pose,
        width: f64,
        probability: f64,
        surface_points: u32,
        pairs: u32,
        passing: u32,
        collision_free: u32,
        rejections: Rejections,
    });
}

#[test]
fn episode_messages_layout() {
    let _ = assert_packed!(EpisodeCmd {
        header: Header,
        action: u32,
        setup: u32,
        seed: u64
    });
    let _ = assert_packed!(EpisodeStart {
        header: Header,
        setup: u32,
        reserved: u32,
        seed: u64,
        target_min: [f64; 3],
        target_max: [f64; 3],
        camera_pose: Pose,
    });
    let _ = assert_packed!(ObjectRecord {
        kind: u32,
        is_target: u32,
        size: [f64; 3],
        scale: f64,
        pose: Pose,
        mass: f64,
        friction: f64,
        surface_noise: f64,
        mesh_path: [u8; MESH_PATH_BYTES],
    });
    let _ = assert_packed!(ExecutedGrasp {
        executed: u32,
        reserved: u32,
        hand_pose: Pose,
        opening: f64,
        force: f64,
        probability: f64
    });
    let _ = assert_packed!(EpisodeResult {
        header: Header,
        outcome: u32,
        reason: u32,
        setup: u32,
        views: u32,
        seed: u64,
        search_time_s: f64,
        distance_m: f64,
        grasp_probability: f64,
        grasp: ExecutedGrasp,
        planned_grasp: PlannedGrasp,
        approach_contact: ApproachContact,
        object_count: u32,
        target_index: u32,
        execution_views: u32,
        reserved: u32,
        objects: [ObjectRecord; MAX_SCENE_OBJECTS],
        frames: u64,
        control_steps: u64,
        exploration: Exploration,
        sim_rejections: Rejections,
        controller_rejections: Rejections,
        integrator_rejections: Rejections,
        planner_rejections: Rejections,
        grasper_rejections: Rejections,
        robot: RobotCounters,
        map_surface: SurfaceError,
    });
    let _ = assert_packed!(SurfaceError {
        points: u64,
        mean_m: f64,
        median_m: f64,
        p90_m: f64,
    });
    let _ = assert_packed!(RobotCounters {
        arm: u32,
        protective_stops: u32,
        cycles: u64,
        missed: u64,
        longest_miss_run: u64,
        refused_non_finite: u64,
        refused_limits: u64,
        position_limit_holds: u64,
        rate_limited: u64,
        unreachable_views: u64,
        unreachable_grasps: u64,
        sim_overruns: u64,
        recoveries: u64,
        stopped_cycles: u64,
    });
    let _ = assert_packed!(ApproachContact {
        touched: u32,
        part: u32,
        object: i32,
        phase: u32,
        point: [f64; 3],
        depth: f64,
        hand_pose: Pose,
    });
    let _ = assert_packed!(Exploration {
        first_box_entropy: f64,
        last_box_entropy: f64,
        chosen_views: u64,
        plans: u32,
        view_changes: u32,
        last_chosen: u32,
        reserved: u32
    });
    let _ = assert_packed!(StageStatus {
        header: Header,
        stage: u32,
        ready: u32,
        pid: u64,
        sent: [u64; STATUS_STREAMS],
        received: [u64; STATUS_STREAMS]
    });
}

#[test]
fn type_names_carry_a_version() {
    use iceoryx2::prelude::ZeroCopySend;
    // SAFETY: type_name only returns the static string set by the derive.
    let names = unsafe {
        [
            DepthFrame::type_name(),
            MapSnapshot::type_name(),
            RobotState::type_name(),
            TwistCmd::type_name(),
            GripperCmd::type_name(),
            ViewPlan::type_name(),
            GraspPlan::type_name(),
            EpisodeCmd::type_name(),
            EpisodeStart::type_name(),
            EpisodeResult::type_name(),
            StageStatus::type_name(),
            ResumeRequest::type_name(),
        ]
    };
    for n in names {
        assert!(
            n.starts_with("pcag.") && n.contains(".v"),
            "{n} lacks a versioned pcag name"
        );
    }
}

#[test]
fn fixed_strings_round_trip_and_truncate_at_char_boundaries() {
    let mut buf = [0u8; 8];
    assert_eq!(write_fixed_str(&mut buf, "ab"), 2);
    assert_eq!(read_fixed_str(&buf), "ab");
    assert_eq!(write_fixed_str(&mut buf, "ééééé"), 8);
    assert_eq!(write_fixed_str(&mut buf, "aéééé"), 7);
    assert_eq!(read_fixed_str(&buf), "aééé");
}

#[test]
fn the_robot_state_window_stays_small() {
    // The window's samples are preallocated per subscriber (see `services::ROBOT_STATE`): keep
    // the whole pool of the state stream in the low megabytes.
    let spec = crate::services::ROBOT_STATE.spec;
    let samples = spec.max_subscribers * (spec.window + spec.borrowed) + spec.window + 1;
    let bytes = samples * size_of::<RobotState>();
    assert!(
        bytes < 4 << 20,
        "{samples} samples of {} B",
        size_of::<RobotState>()
    );
}

#[test]
fn plans_and_commands_reject_what_they_cannot_carry() {
    let mut view = ViewPlan {
        header: Header::default(),
        map_frame_seq: 1,
        view_index: 1,
        candidate_count: 2,
        chosen: 1,
        policy: 0,
        look_at: [0.0; 3],
        radius: 0.3,
        camera_pose: Pose::IDENTITY,
        box_entropy: 0.0,
        rays: 0,
        voxels: 0,
        unreachable: 0,
        reserved: 0,
        rejections: Rejections::default(),
        map_rejections: Rejections::default(),
        candidates: [ViewCandidate {
            pose: Pose::IDENTITY,
            ..ViewCandidate::default()
        }; MAX_VIEW_CANDIDATES],
    };
    assert_eq!(view.check(), Ok(()));
    view.chosen = 2;
    assert_eq!(view.check(), Err(RejectKind::BadCount));
    view.chosen = 0;
    view.candidate_count = 1000;
    assert_eq!(view.check(), Err(RejectKind::BadCount));
    view.candidate_count = 2;
    view.candidates[0].pose.position[1] = f64::NAN;
    assert_eq!(view.check(), Err(RejectKind::NonFinitePose));

    let mut grasp = GraspPlan {
        found: 1,
        pose: Pose::IDENTITY,
        width: 0.04,
        probability: 0.9,
        ..GraspPlan::default()
    };
    assert_eq!(grasp.check(), Ok(()));
    grasp.probability = 7.0;
    assert_eq!(grasp.check(), Err(RejectKind::NonFiniteCommand));
    grasp.probability = f64::NAN;
    assert_eq!(grasp.check(), Err(RejectKind::NonFiniteCommand));
    grasp.probability = 0.9;
    grasp.pose.orientation_xyzw = [0.0, 0.0, 0.0, 3.0];
    assert_eq!(grasp.check(), Err(RejectKind::NonFinitePose));

    let mut twist = TwistCmd::default();
    assert_eq!(twist.check(), Ok(()));
    twist.phase = 99;
    assert_eq!(twist.check(), Err(RejectKind::NonFiniteCommand));
    twist.phase = 0;
    twist.joints.valid = 1;
    twist.joints.dq[3] = f64::INFINITY;
    assert_eq!(twist.check(), Err(RejectKind::NonFiniteCommand));

    let mut gripper = GripperCmd {
        action: GripperAction::Close as u32,
        force: 10.0,
        ..GripperCmd::default()
    };
    assert_eq!(gripper.check(), Ok(()));
    gripper.force = f64::NAN;
    assert_eq!(gripper.check(), Err(RejectKind::NonFiniteCommand));
    gripper.action = 9;
    assert_eq!(gripper.check(), Err(RejectKind::NonFiniteCommand));
}
