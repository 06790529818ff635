//! The map exchange through iceoryx2: every MapSnapshot a subscriber receives is the full map at
//! its publication, bit for bit, although the writer copies only the blocks a reused sample
//! lacks, with frames fused between the publications (so that a publication also copies
//! blocks its own frame did not change); also after the publisher is replaced (a restarted
//! integrator, whose writer copies on two threads) and after a reset. The blocks' classes that
//! come with it (at the truncation throughout or not) are those of its blocks.

use config::Config;
use integrator::{FrameView, MapHeader, MapWriter, SigmaTable, TsdfVolume};
use nalgebra::{Isometry3, Vector3};
use pcag_core::geometry::look_at;
use runtime::ipc::{DomainCleanup, Inbox, Ipc, Outbox};
use std::collections::VecDeque;
use wire::grid::{blocks_as_voxels, MAX_BLOCKS};
use wire::services::MAP_SNAPSHOT;
use wire::truncated::TruncatedBlocks;
use wire::{MapSnapshot, Pose, Setup};

/// The maps published so far that a subscriber may still receive: (seq, voxel bits).
struct Published {
    maps: VecDeque<(u64, Vec<u32>)>,
}

impl Published {
    fn remember(&mut self, seq: u64, volume: &TsdfVolume) {
        let bits = bits_of(volume.voxels());
        self.maps.push_back((seq, bits));
        if self.maps.len() > 6 {
            self.maps.pop_front();
        }
    }

    fn expected(&self, seq: u64) -> &[u32] {
        &self
            .maps
            .iter()
            .find(|(s, _)| *s == seq)
            .unwrap_or_else(|| panic!("map {seq} is older than the test keeps"))
            .1
    }
}

fn bits_of(voxels: &[wire::grid::Voxel]) -> Vec<u32> {
    voxels
        .iter()
        .flat_map(|v| [v.mu, v.weight, v.tau2, v.v].map(f32::to_bits))
        .collect()
}

/// Checks one received sample against the map published under its sequence number.
fn check(sample: &MapSnapshot, published: &Published, volume: &TsdfVolume) -> u64 {
    let seq = sample.header.seq;
    let voxels = sample.voxels().expect("a valid geometry");
    assert_eq!(
        bits_of(voxels),
        published.expected(seq),
        "map {seq} differs from the full map"
    );
    assert_eq!(sample.geometry, *volume.geometry());
    assert_eq!(sample.camera_joints, header(seq).camera_joints);
    let used = volume.blocks().len();
    let tail = blocks_as_voxels(&sample.blocks[used..MAX_BLOCKS]);
    assert!(tail.iter().all(|v| bits_of(&[*v]).iter().all(|&b| b == 0)));
    // Each block's class is that of the full map's block, and no block beyond is classed.
    assert_eq!(
        sample.truncated,
        TruncatedBlocks::of_voxels(voxels, sample.geometry.truncation),
        "map {seq}'s block classes differ from its blocks'"
    );
    seq
}

/// How many blocks of `sample` are at the truncation throughout.
fn truncated_count(sample: &MapSnapshot) -> u32 {
    sample.truncated.bits.iter().map(|w| w.count_ones()).sum()
}

/// Camera poses circling the target, a few degrees apart (a moving camera).
fn poses(centre: Vector3<f64>, count: usize) -> Vec<Isometry3<f64>> {
    (0..count)
        .map(|i| {
            let azimuth = (i as f64 * 9.0).to_radians();
            let polar = (20.0 + 25.0 * (i as f64 * 0.3).sin().abs()).to_radians();
            let eye = centre
                + 0.4
                    * Vector3::new(
                        polar.sin() * azimuth.cos(),
                        polar.sin() * azimuth.sin(),
                        polar.cos(),
                    );
            look_at(&eye, &centre)
        })
        .collect()
}

fn header(seq: u64) -> MapHeader {
    MapHeader {
        episode: 1,
        seq,
        world_time_ns: seq * 200_000_000,
        frame_seq: seq,
        frames_integrated: seq,
        update_index: seq as u32,
        camera_pose: Pose::IDENTITY,
        // Different in every publication, so a reused sample shows whether it was rewritten.
        camera_joints: wire::ArmJoints {
            valid: 1,
            reserved: 0,
            q: [seq as f64; wire::ARM_JOINTS],
        },
        rejections: wire::Rejections::default(),
    }
}

fn publish(
    outbox: &Outbox<MapSnapshot>,
    writer: &mut MapWriter,
    volume: &TsdfVolume,
    seq: u64,
) -> integrator::WriteStats {
    // SAFETY: one writer serves this outbox's publisher alone.
    unsafe { outbox.send_with_raw(|m| writer.write(m, &header(seq), volume)) }
        .expect("send the map")
}

#[test]
fn every_received_map_is_the_full_map_bit_for_bit() {
    let cleanup = DomainCleanup::new(format!("pcag_mapx_{}_", std::process::id()));
    let config = Config::default();
    let mut world = sim::world::World::new(&config, Setup::Clutter, 4, 1).expect("scene");
    let (tmin, tmax) = world.scene.target_box();
    let centre = Vector3::from(core::array::from_fn::<f64, 3, _>(|i| {
        0.5 * (tmin[i] + tmax[i])
    }));
    let mut volume = TsdfVolume::new(&config.integrator, tmin, tmax);
    let sigma = SigmaTable::for_sensor(config.camera.noise.sensor());
    let (w, h) = (config.camera.width as usize, config.camera.height as usize);
    let mut depth = vec![0.0f32; w * h];

    let publisher_ipc = Ipc::open(cleanup.prefix(), "integrator").expect("node");
    let subscriber_ipc = Ipc::open(cleanup.prefix(), "consumers").expect("node");
    let mut outbox = Some(publisher_ipc.outbox(&MAP_SNAPSHOT).expect("publisher"));
    // Three consumers with different habits: one takes every map at once, one takes the
    // newest every third publication, one holds each map it takes over two publications.
    let eager: Inbox<MapSnapshot> = subscriber_ipc.inbox(&MAP_SNAPSHOT).expect("subscriber");
    let lazy: Inbox<MapSnapshot> = subscriber_ipc.inbox(&MAP_SNAPSHOT).expect("subscriber");
    let holder: Inbox<MapSnapshot> = subscriber_ipc.inbox(&MAP_SNAPSHOT).expect("subscriber");
    let mut held = None;

    let mut writer = MapWriter::new();
    let mut published = Published {
        maps: VecDeque::new(),
    };
    let (mut received, mut partial, mut copied, mut whole) = (0, 0, 0, 0);
    let mut truncated_seen = 0;
    let frames = 54;
    let mut seq = 0;
    for (i, pose) in poses(centre, frames).into_iter().enumerate() {
        if i == 18 {
            // A restarted integrator: a new publisher with a new pool, and a writer that knows
            // none of its samples (and copies on two threads from here on).
            drop(outbox.take());
            outbox = Some(publisher_ipc.outbox(&MAP_SNAPSHOT).expect("new publisher"));
            writer = MapWriter::with_threads(2);
        }
        if i == 36 {
            // A new episode empties the map: every block changes.
            volume.reset(&config.integrator, tmin, tmax);
        }
        world.place_camera(pose);
        world.render_depth(&mut depth);
        volume.integrate(
            &FrameView {
                width: w,
                height: h,
                intrinsics: world.camera.intrinsics,
                camera_to_world: pose,
                depth: &depth,
            },
            &sigma,
        );
        if i % 3 == 1 {
            // A frame between two policy frames: fused, not published, so the next
            // publication also copies blocks that its own frame did not change.
            continue;
        }
        seq += 1;
        let stats = publish(
            outbox.as_ref().expect("a publisher"),
            &mut writer,
            &volume,
            seq,
        );
        published.remember(seq, &volume);
        if stats.whole {
            whole += 1;
        } else {
            partial += 1;
            copied += stats.blocks_copied;
        }

        if let Some(s) = eager.receive_newest().expect("receive") {
            assert_eq!(check(&s, &published, &volume), seq);
            received += 1;
            truncated_seen = truncated_seen.max(truncated_count(&s));
        }
        if i % 3 == 2 {
            if let Some(s) = lazy.receive_newest().expect("receive") {
                check(&s, &published, &volume);
                received += 1;
            }
        }
        if i % 2 == 0 {
            held = None;
            if let Some(s) = holder.receive_newest().expect("receive") {
                check(&s, &published, &volume);
                received += 1;
                held = Some(s);
            }
        }
    }
    drop(held);
    let publications = seq as usize;
    assert!(
        received >= publications + publications / 3,
        "{received} maps received"
    );
    // The point: most publications reused a sample and copied only some blocks.
    let blocks = volume.blocks().len();
    assert!(
        partial > publications / 2,
        "{partial} partial writes of {publications}"
    );
    assert!(
        copied < partial * blocks,
        "partial writes copied {copied} blocks, as many as whole ones"
    );
    assert!(whole < publications / 2, "{whole} whole writes");
    // The classes were tested on maps with blocks of both kinds.
    assert!(
        truncated_seen > 0 && (truncated_seen as usize) < blocks,
        "{truncated_seen} of {blocks} blocks at the truncation"
    );
}
