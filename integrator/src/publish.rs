//! Writing the map into MapSnapshot samples at the cost of what changed.
//!
//! The publisher owns a fixed pool of samples in its shared-memory segment and loans them out
//! again once every subscriber has released them. A sample comes back holding exactly what the
//! publisher last wrote into it: subscribers map the segment read-only and iceoryx2 keeps its
//! own bookkeeping outside the payload. So [`MapWriter`] remembers, per sample address, the map
//! version it last wrote there, and on reuse copies only the blocks whose version is newer
//! (every field besides the blocks and their classes is rewritten each time). Each block copied
//! is classified as it lands ([`wire::truncated`]: at the truncation throughout or not), so the
//! sample's classes always describe its blocks. A sample it has not written in this
//! process's life (a fresh pool, a restarted integrator) is written whole, including the zero
//! tail beyond the used blocks. The result is the full map, bit for bit, in every sample sent:
//! `tests/map_exchange.rs` checks that through iceoryx2 on every publication, with subscribers
//! holding samples in different patterns and across a restart of the publisher.
//!
//! With two threads (and at least [`FORK_BLOCKS`] blocks to copy) the blocks are split in two
//! halves of equal count, one per thread, the second a thread kept parked for it
//! ([`crate::parallel::Worker`]): the copy is bound by one core's memory traffic, and the
//! integrator's second thread is idle while it publishes (the planner and the grasper wait for
//! this map).

use crate::parallel::Worker;
use crate::volume::TsdfVolume;
use runtime::clock::monotonic_ns;
use wire::grid::{VoxelBlock, MAX_BLOCKS};
use wire::truncated::{block_at_truncation, TruncatedBlocks, TRUNCATED_WORDS};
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
    /// The truncation the blocks were classified under (its bits).
    truncation: u64,
}

/// Remembers what it wrote into each sample of a publisher's pool (see the module docs).
#[derive(Debug, Default)]
pub struct MapWriter {
    written: Vec<Written>,
    /// The second thread that copies with the calling one, if any.
    worker: Option<Worker>,
}

impl MapWriter {
    /// A writer that knows no sample yet and copies on the calling thread.
    pub fn new() -> Self {
        Self::default()
    }

    /// The same, copying on two threads when `threads` > 1 (see the module docs); the second
    /// is started here, with the calling thread's scheduling.
    ///
    /// # Panics
    /// When the second thread cannot be started.
    pub fn with_threads(threads: u32) -> Self {
        Self {
            written: Vec::new(),
            worker: (threads > 1)
                .then(|| Worker::start().expect("start the publication's second thread")),
        }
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
        let truncation = volume.geometry().truncation;
        let known = self
            .written
            .iter()
            .position(|w| w.address == address)
            .map(|i| self.written.swap_remove(i))
            .filter(|w| w.volume == volume.id() && w.truncation == truncation.to_bits());
        let blocks = volume.blocks();
        // SAFETY: the caller's contract; `m` is valid for writes of a whole MapSnapshot.
        let stats = unsafe {
            write_fields(m, header, volume);
            let dst = core::ptr::addr_of_mut!((*m).blocks).cast::<VoxelBlock>();
            let since = known.map(|w| w.version);
            let versions = volume.block_versions();
            let (blocks_copied, classes) = copy_newer(
                dst,
                blocks,
                versions,
                since,
                truncation,
                self.worker.as_ref(),
            );
            let truncated = core::ptr::addr_of_mut!((*m).truncated);
            if since.is_none() {
                let tail = MAX_BLOCKS - blocks.len();
                core::ptr::write_bytes(dst.add(blocks.len()), 0, tail);
                truncated.write(TruncatedBlocks::default());
            }
            // The blocks not copied keep the classes written with them.
            classes.apply(&mut (*truncated).bits);
            core::ptr::addr_of_mut!((*truncated).complete).write(1);
            let stats = WriteStats {
                blocks_copied,
                whole: since.is_none(),
            };
            // The transport latency starts once the copy is done.
            core::ptr::addr_of_mut!((*m).header.sent_mono_ns).write(monotonic_ns());
            stats
        };
        self.written.push(Written {
            address,
            volume: volume.id(),
            version: volume.version(),
            truncation: truncation.to_bits(),
        });
        stats
    }
}

/// Blocks to copy below which the copy stays on one thread: waking the second thread and
/// waiting for it costs about as much as copying this many (256 KB).
const FORK_BLOCKS: usize = 32;

/// The destination of a copy, shared by the two threads that write disjoint blocks of it.
struct Destination(*mut VoxelBlock);

// SAFETY: the threads write disjoint blocks (see `copy_newer`).
unsafe impl Sync for Destination {}

impl Destination {
    fn get(&self) -> *mut VoxelBlock {
        self.0
    }
}

/// The classes of the blocks one copy wrote ([`wire::truncated`]).
#[derive(Debug, Clone, Copy, Default)]
struct Classes {
    /// Bit per block: written.
    written: [u64; TRUNCATED_WORDS],
    /// Bit per block: written and at the truncation throughout.
    truncated: [u64; TRUNCATED_WORDS],
}

impl Classes {
    fn add(&mut self, block: usize, truncated: bool) {
        let (word, bit) = (block / 64, block % 64);
        self.written[word] |= 1 << bit;
        self.truncated[word] |= u64::from(truncated) << bit;
    }

    /// The sample's bits with these blocks' classes replacing what it held for them.
    fn apply(&self, bits: &mut [u64; TRUNCATED_WORDS]) {
        for ((bits, written), truncated) in bits.iter_mut().zip(&self.written).zip(&self.truncated)
        {
            *bits = *bits & !written | truncated;
        }
    }

    fn merge(mut self, other: &Self) -> Self {
        for w in 0..TRUNCATED_WORDS {
            self.written[w] |= other.written[w];
            self.truncated[w] |= other.truncated[w];
        }
        self
    }
}

/// Copies the blocks whose version is above `since` (all of them with `None`), each classified
/// ([`block_at_truncation`] under `truncation`) as it lands; on the calling thread and
/// `worker`, or on the calling thread alone when there is no worker or fewer than
/// [`FORK_BLOCKS`] blocks to copy. Returns how many and their classes.
///
/// # Safety
/// `dst` is valid for writes of `blocks.len()` blocks and does not overlap `blocks`.
unsafe fn copy_newer(
    dst: *mut VoxelBlock,
    blocks: &[VoxelBlock],
    versions: &[u64],
    since: Option<u64>,
    truncation: f64,
    worker: Option<&Worker>,
) -> (usize, Classes) {
    let newer = |i: usize| since.is_none_or(|s| versions[i] > s);
    let n = blocks.len();
    // Counted only where a second thread could take half.
    let forked = worker
        .map(|w| (w, (0..n).filter(|&i| newer(i)).count()))
        .filter(|&(_, total)| total >= FORK_BLOCKS);
    let Some((worker, total)) = forked else {
        // SAFETY: the caller's contract.
        return unsafe { copy_runs(dst, blocks, 0..n, newer, truncation) };
    };
    // Where half of the blocks to copy lie before.
    let split = (0..n).filter(|&i| newer(i)).nth(total / 2).unwrap_or(n);
    let dst = Destination(dst);
    let (upper, lower) = worker.join(
        // SAFETY: the caller's contract; the two ranges are disjoint.
        || unsafe { copy_runs(dst.get(), blocks, split..n, newer, truncation) },
        || unsafe { copy_runs(dst.get(), blocks, 0..split, newer, truncation) },
    );
    (upper.0 + lower.0, upper.1.merge(&lower.1))
}

/// Copies the blocks of `range` for which `newer` holds, one at a time, and classifies each
/// in the destination while it is in the cache (a block is 8 KB); returns how many and their
/// classes.
///
/// # Safety
/// `dst` is valid for writes of `blocks.len()` blocks and does not overlap `blocks`; nobody
/// else accesses its blocks in `range` meanwhile.
unsafe fn copy_runs(
    dst: *mut VoxelBlock,
    blocks: &[VoxelBlock],
    range: std::ops::Range<usize>,
    newer: impl Fn(usize) -> bool,
    truncation: f64,
) -> (usize, Classes) {
    let mut classes = Classes::default();
    let mut copied = 0;
    for i in range.filter(|&i| newer(i)) {
        // SAFETY: i lies within both; the caller guarantees no overlap and that nobody else
        // touches block i of `dst`, which is initialised once written.
        let written = unsafe {
            let to = dst.add(i);
            core::ptr::copy_nonoverlapping(blocks.as_ptr().add(i), to, 1);
            &*to
        };
        classes.add(i, block_at_truncation(&written.voxels, truncation));
        copied += 1;
    }
    (copied, classes)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A block whose voxels all carry `tag` as their weight, at the truncation throughout when
    /// `free` (μ̂ = `TRUNCATION`, observed).
    fn block(tag: f32, free: bool) -> VoxelBlock {
        let mut b = VoxelBlock::default();
        for v in &mut b.voxels {
            v.weight = tag;
            v.mu = if free { TRUNCATION as f32 } else { 0.0 };
        }
        b
    }

    const TRUNCATION: f64 = 0.015f32 as f64;

    #[test]
    fn both_thread_counts_copy_and_classify_exactly_the_newer_blocks() {
        let n = 97;
        let free = |i: usize| i % 4 == 1;
        let source: Vec<VoxelBlock> = (0..n).map(|i| block(i as f32 + 1.0, free(i))).collect();
        // Versions in runs and singletons, some at the boundary `since` itself.
        let versions: Vec<u64> = (0..n as u64).map(|i| (i * 7919 + i / 5) % 13).collect();
        let worker = Worker::start().expect("a thread");
        for since in [None, Some(0), Some(6), Some(12)] {
            for two_threads in [false, true] {
                let mut dst: Vec<VoxelBlock> = (0..n).map(|_| block(-1.0, false)).collect();
                // SAFETY: `dst` holds n blocks and is a separate allocation.
                let (copied, classes) = unsafe {
                    copy_newer(
                        dst.as_mut_ptr(),
                        &source,
                        &versions,
                        since,
                        TRUNCATION,
                        two_threads.then_some(&worker),
                    )
                };
                let newer = |i: usize| since.is_none_or(|s| versions[i] > s);
                assert_eq!(copied, (0..n).filter(|&i| newer(i)).count());
                for (i, b) in dst.iter().enumerate() {
                    let expected = if newer(i) { i as f32 + 1.0 } else { -1.0 };
                    assert!(
                        b.voxels.iter().all(|v| v.weight == expected),
                        "block {i}, since {since:?}, two threads {two_threads}"
                    );
                }
                // Applied to bits that call every block at the truncation: the copied ones
                // take their own class, the others keep theirs.
                let mut bits = [u64::MAX; TRUNCATED_WORDS];
                classes.apply(&mut bits);
                for i in 0..n {
                    let bit = bits[i / 64] >> (i % 64) & 1 == 1;
                    assert_eq!(bit, !newer(i) || free(i), "block {i}, since {since:?}");
                }
            }
        }
    }
}
