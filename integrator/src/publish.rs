//! Writing the map into MapSnapshot samples at the cost of what changed.
//!
//! The publisher owns a fixed pool of samples in its shared-memory segment and loans them out
//! again once every subscriber has released them. A sample comes back holding exactly what the
//! publisher last wrote into it: subscribers map the segment read-only and iceoryx2 keeps its
//! own bookkeeping outside the payload. So [`MapWriter`] remembers, per sample address, the map
//! version it last wrote there, and on reuse copies only the blocks whose version is newer
//! (every field besides the blocks is rewritten each time). A sample it has not written in this
//! process's life (a fresh pool, a restarted integrator) is written whole, including the zero
//! tail beyond the used blocks. The result is the full map, bit for bit, in every sample sent:
//! `tests/map_exchange.rs` checks that through iceoryx2 on every publication, with subscribers
//! holding samples in different patterns and across a restart of the publisher.

use crate::volume::TsdfVolume;
use runtime::clock::monotonic_ns;
use wire::grid::{VoxelBlock, MAX_BLOCKS};
use wire::{MapSnapshot, Pose};

/// Everything of a MapSnapshot but its voxels.
#[derive(Debug, Clone, Copy)]
pub struct MapHeader {
    /// Episode.
    pub episode: u32,
    /// Publication count in this episode.
    pub seq: u64,
    /// World time of the newest frame included, ns.
    pub world_time_ns: u64,
    /// Sequence of the newest frame included.
    pub frame_seq: u64,
    /// Frames fused in this episode.
    pub frames_integrated: u64,
    /// Policy updates so far, counting this one.
    pub update_index: u32,
    /// Camera pose of the newest frame included.
    pub camera_pose: Pose,
    /// On an arm, its joints at that frame.
    pub camera_joints: wire::ArmJoints,
    /// The integrator's rejection counters.
    pub rejections: wire::Rejections,
}

/// What one write cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteStats {
    /// Blocks copied into the sample.
    pub blocks_copied: usize,
    /// True if the sample was written whole (not written before by this writer).
    pub whole: bool,
}

/// What a writer knows of one sample it wrote.
#[derive(Debug, Clone, Copy)]
struct Written {
    address: usize,
    volume: u64,
    version: u64,
}

/// Remembers what it wrote into each sample of a publisher's pool (see the module docs).
#[derive(Debug, Default)]
pub struct MapWriter {
    written: Vec<Written>,
}

impl MapWriter {
    /// A writer that knows no sample yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets every sample (after the publisher, and so its pool, was replaced).
    pub fn forget(&mut self) {
        self.written.clear();
    }

    /// Writes the map of `volume` with the fields of `header` into the sample at `m`.
    ///
    /// # Safety
    /// `m` points to a writable MapSnapshot that stays in place for the writer's life and that
    /// nobody else writes: either never written by this writer (it may then be uninitialised),
    /// or holding exactly what this writer last wrote into it. Samples of one iceoryx2
    /// publisher's pool, loaned from it, are such; a writer must not be used with two
    /// publishers at once (call [`MapWriter::forget`] when the publisher is replaced).
    pub unsafe fn write(
        &mut self,
        m: *mut MapSnapshot,
        header: &MapHeader,
        volume: &TsdfVolume,
    ) -> WriteStats {
        let address = m as usize;
        let known = self
            .written
            .iter()
            .position(|w| w.address == address)
            .map(|i| self.written.swap_remove(i))
            .filter(|w| w.volume == volume.id());
        let blocks = volume.blocks();
        // SAFETY: the caller's contract; `m` is valid for writes of a whole MapSnapshot.
        let stats = unsafe {
            write_fields(m, header, volume);
            let dst = core::ptr::addr_of_mut!((*m).blocks).cast::<VoxelBlock>();
            let stats = match known {
                Some(w) => WriteStats {
                    blocks_copied: copy_newer(dst, blocks, volume.block_versions(), w.version),
                    whole: false,
                },
                None => {
                    core::ptr::copy_nonoverlapping(blocks.as_ptr(), dst, blocks.len());
                    let tail = MAX_BLOCKS - blocks.len();
                    core::ptr::write_bytes(dst.add(blocks.len()), 0, tail);
                    WriteStats {
                        blocks_copied: blocks.len(),
                        whole: true,
                    }
                }
            };
            // The transport latency starts once the copy is done.
            core::ptr::addr_of_mut!((*m).header.sent_mono_ns).write(monotonic_ns());
            stats
        };
        self.written.push(Written {
            address,
            volume: volume.id(),
            version: volume.version(),
        });
        stats
    }
}

/// Copies the blocks whose version is above `since`, merging runs of them into one copy each.
///
/// # Safety
/// `dst` is valid for writes of `blocks.len()` blocks and does not overlap `blocks`.
unsafe fn copy_newer(
    dst: *mut VoxelBlock,
    blocks: &[VoxelBlock],
    versions: &[u64],
    since: u64,
) -> usize {
    let mut copied = 0;
    let mut i = 0;
    while i < blocks.len() {
        if versions[i] <= since {
            i += 1;
            continue;
        }
        let start = i;
        while i < blocks.len() && versions[i] > since {
            i += 1;
        }
        // SAFETY: start..i lies within both; the caller guarantees no overlap.
        unsafe {
            core::ptr::copy_nonoverlapping(blocks.as_ptr().add(start), dst.add(start), i - start)
        };
        copied += i - start;
    }
    copied
}

/// Writes every field of the snapshot but the blocks (the send time is stamped after them).
///
/// # Safety
/// `m` is valid for writes of a MapSnapshot.
unsafe fn write_fields(m: *mut MapSnapshot, h: &MapHeader, volume: &TsdfVolume) {
    use core::ptr::addr_of_mut;
    // SAFETY: raw-pointer writes of plain fields within the sample.
    unsafe {
        addr_of_mut!((*m).header).write(wire::Header {
            episode: h.episode,
            reserved: 0,
            seq: h.seq,
            world_time_ns: h.world_time_ns,
            sent_mono_ns: 0,
        });
        addr_of_mut!((*m).frame_seq).write(h.frame_seq);
        addr_of_mut!((*m).frames_integrated).write(h.frames_integrated);
        addr_of_mut!((*m).update_index).write(h.update_index);
        addr_of_mut!((*m).reserved).write(0);
        addr_of_mut!((*m).camera_pose).write(h.camera_pose);
        addr_of_mut!((*m).camera_joints).write(h.camera_joints);
        addr_of_mut!((*m).geometry).write(*volume.geometry());
        addr_of_mut!((*m).rejections).write(h.rejections);
    }
}
