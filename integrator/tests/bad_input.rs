//! Bad frames never touch the map: invalid depth pixels (NaN, ±inf, 0, negative) are skipped
//! one by one, and a frame of the wrong size, with bad intrinsics, a non-finite or non-rigid
//! pose, no pose at all (the robot's states did not cover it), a stale sequence or world time,
//! or from another episode is rejected and counted, the map unchanged bit for bit.

mod common;

use config::IntegratorConfig;
use integrator::{FrameCheck, TsdfVolume};
use nalgebra::Vector3;
use pcag_core::geometry::look_at;
use pcag_core::sensor::Nguyen;
use wire::{DepthFrame, Header, Intrinsics, Pose, RejectKind, ZeroValid};

const W: u32 = 160;
const H: u32 = 120;

fn zeroed_frame() -> Box<DepthFrame> {
    fn assert_zero_valid<T: ZeroValid>() {}
    assert_zero_valid::<DepthFrame>();
    // SAFETY: DepthFrame is ZeroValid: all-zero bytes are a valid value.
    unsafe { Box::<DepthFrame>::new_zeroed().assume_init() }
}

fn camera() -> Pose {
    let target = Vector3::new(0.0, 0.0, 0.05);
    Pose::from_isometry(&look_at(&(target + Vector3::new(0.0, -0.1, 0.4)), &target))
}

fn good_frame(seq: u64) -> Box<DepthFrame> {
    let mut f = zeroed_frame();
    let k = Intrinsics::from_vertical_fov(W, H, 55f64.to_radians());
    let pose = camera().to_isometry();
    let depth = common::render(&pose, &k, W as usize, H as usize, &[&common::plane(0.0)]);
    f.header = Header {
        episode: 1,
        seq,
        world_time_ns: seq * 1000,
        ..Header::default()
    };
    f.width = W;
    f.height = H;
    f.intrinsics = k;
    f.depth[..depth.len()].copy_from_slice(&depth);
    f
}

fn map_bytes(v: &TsdfVolume) -> Vec<u8> {
    v.voxels()
        .iter()
        .flat_map(|x| [x.mu, x.weight, x.tau2, x.v])
        .flat_map(|f| f.to_bits().to_le_bytes())
        .collect()
}

fn sigma() -> integrator::SigmaTable {
    integrator::SigmaTable::for_sensor(&Nguyen)
}

fn setup() -> (TsdfVolume, FrameCheck) {
    let config = IntegratorConfig {
        resolution: 40,
        ..IntegratorConfig::default()
    };
    let mut volume = TsdfVolume::new(&config, [-0.05, -0.05, 0.0], [0.05, 0.05, 0.1]);
    let mut check = FrameCheck::new(W, H);
    check.start_episode(1);
    volume
        .ingest(&mut check, &good_frame(1), Some(&camera()), &sigma())
        .expect("a good frame is fused");
    (volume, check)
}

#[test]
fn invalid_pixels_are_skipped_and_counted() {
    let (mut volume, mut check) = setup();
    let before = map_bytes(&volume);
    let mut f = good_frame(2);
    let n = (W * H) as usize;
    for (i, d) in f.depth[..n].iter_mut().enumerate() {
        *d = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.3][i % 5];
    }
    let stats = volume
        .ingest(&mut check, &f, Some(&camera()), &sigma())
        .expect("a frame of invalid pixels is still well formed");
    assert_eq!(stats.voxels_updated, 0);
    assert_eq!(
        map_bytes(&volume),
        before,
        "no invalid pixel may touch the map"
    );
    assert_eq!(check.rejections.invalid_pixels, n as u64);
    assert_eq!(check.rejections.total_rejected(), 0);
}

#[test]
fn malformed_frames_are_rejected_counted_and_leave_the_map_bit_identical() {
    let (mut volume, mut check) = setup();
    let before = map_bytes(&volume);
    let good = Some(camera());
    let mut cases: Vec<(Box<DepthFrame>, Option<Pose>, RejectKind)> = Vec::new();
    let mut f = good_frame(10);
    f.width = W / 2;
    cases.push((f, good, RejectKind::FrameSize));
    let mut f = good_frame(11);
    f.height = 10_000;
    cases.push((f, good, RejectKind::FrameSize));
    let mut f = good_frame(12);
    f.intrinsics.fx = f64::NAN;
    cases.push((f, good, RejectKind::FrameIntrinsics));
    let mut pose = camera();
    pose.position[2] = f64::INFINITY;
    cases.push((good_frame(13), Some(pose), RejectKind::NonFinitePose));
    let mut pose = camera();
    pose.orientation_xyzw = [0.0, 0.0, 0.0, 2.0];
    cases.push((good_frame(14), Some(pose), RejectKind::NonFinitePose));
    cases.push((good_frame(17), None, RejectKind::PoseUnavailable));
    let mut f = good_frame(15);
    f.header.episode = 7;
    cases.push((f, good, RejectKind::WrongEpisode));
    cases.push((good_frame(1), good, RejectKind::StaleSequence));
    let mut f = good_frame(18);
    f.header.world_time_ns = 500; // before the accepted frame's 1000 ns
    cases.push((f, good, RejectKind::StaleSequence));
    for (frame, pose, kind) in &cases {
        assert_eq!(
            volume
                .ingest(&mut check, frame, pose.as_ref(), &sigma())
                .unwrap_err(),
            *kind
        );
        assert_eq!(map_bytes(&volume), before, "{kind:?} touched the map");
    }
    for kind in [
        RejectKind::FrameSize,
        RejectKind::NonFinitePose,
        RejectKind::StaleSequence,
    ] {
        assert_eq!(check.rejections.count(kind), 2, "{kind:?}");
    }
    for kind in [
        RejectKind::FrameIntrinsics,
        RejectKind::WrongEpisode,
        RejectKind::PoseUnavailable,
    ] {
        assert_eq!(check.rejections.count(kind), 1, "{kind:?}");
    }
    // The stream goes on: the next good frame is fused.
    assert!(volume
        .ingest(&mut check, &good_frame(16), Some(&camera()), &sigma())
        .is_ok());
    assert_ne!(map_bytes(&volume), before);
}
