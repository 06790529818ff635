//! Latency histograms with the same bounds in every process, written on exit as the Java
//! HdrHistogram percentile text (`.hgrm`) and the serialized V2 form (`.hdr`) for merging, and
//! the process's spans of each policy frame ([`crate::frame_spans`]) beside them.

use crate::frame_spans::{FrameSpans, MAX_RECORDS};
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use hdrhistogram::Histogram;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Lowest trackable value, µs.
pub const LOWEST_US: u64 = 1;
/// Highest trackable value, µs (one hour); larger values saturate.
pub const HIGHEST_US: u64 = 3_600_000_000;
/// Significant decimal digits.
pub const SIGFIG: u8 = 3;

/// A histogram with pcag's bounds.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(LOWEST_US, HIGHEST_US, SIGFIG).expect("constant bounds are valid")
}

/// The named latency histograms of one process, and its spans of each policy frame.
pub struct LatencyRecorder {
    stage: &'static str,
    histograms: Vec<(&'static str, Histogram<u64>)>,
    spans: FrameSpans,
}

impl LatencyRecorder {
    /// One histogram per metric, named `<stage>.<metric>` in files and reports.
    pub fn new(stage: &'static str, metrics: &[&'static str]) -> Self {
        Self {
            stage,
            histograms: metrics.iter().map(|m| (*m, new_histogram())).collect(),
            spans: FrameSpans::new(&[], 0),
        }
    }

    /// The same recorder that also keeps spans named `names` of each frame
    /// ([`Self::record_span`]), up to [`MAX_RECORDS`].
    pub fn with_spans(mut self, names: &[&'static str]) -> Self {
        self.spans = FrameSpans::new(names, MAX_RECORDS);
        self
    }

    /// Records span number `index` (the order given to [`Self::with_spans`]) of `frame` of
    /// `episode`, from `start_ns` to `end_ns` (monotonic). Never allocates.
    #[inline]
    pub fn record_span(
        &mut self,
        index: usize,
        episode: u32,
        frame: u64,
        start_ns: u64,
        end_ns: u64,
    ) {
        self.spans.record(index, episode, frame, start_ns, end_ns);
    }

    /// Records a latency in µs for metric number `index` (the order given to [`Self::new`]).
    /// Never allocates; values outside the bounds saturate.
    #[inline]
    pub fn record_us(&mut self, index: usize, us: u64) {
        if let Some((_, h)) = self.histograms.get_mut(index) {
            h.saturating_record(us.max(LOWEST_US));
        }
    }

    /// Records how late a periodic loop of period `period_us` ran (metric `index`), with the
    /// cycles a stall swallowed: a cycle `k` periods late stands for the `k` cycles that did
    /// not run in time, recorded as late by `us − period`, `us − 2·period`, … (HdrHistogram's
    /// correction for coordinated omission), so a 10 ms stall of a 1 ms loop is 10 samples.
    #[inline]
    pub fn record_periodic_us(&mut self, index: usize, us: u64, period_us: u64) {
        if let Some((_, h)) = self.histograms.get_mut(index) {
            let value = us.clamp(LOWEST_US, HIGHEST_US);
            // Cannot fail: the value is within the bounds.
            let _ = h.record_correct(value, period_us.max(LOWEST_US));
        }
    }

    /// Records the time from `start_mono_ns` to now for metric `index`.
    #[inline]
    pub fn record_since(&mut self, index: usize, start_mono_ns: u64) {
        let now = crate::clock::monotonic_ns();
        self.record_us(index, now.saturating_sub(start_mono_ns) / 1000);
    }

    /// The histogram of metric `index`.
    pub fn histogram(&self, index: usize) -> Option<&Histogram<u64>> {
        self.histograms.get(index).map(|(_, h)| h)
    }

    /// Writes every non-empty histogram as `<dir>/<stem>.<metric>.hgrm` and `.hdr`, where the
    /// stem is the stage name plus `suffix` (used to keep a restarted process's files apart),
    /// and the spans, if any, as `<stage>.spans<suffix>.csv`.
    pub fn write_all(&self, dir: &Path, suffix: &str) -> std::io::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let mut written = Vec::new();
        for (metric, h) in &self.histograms {
            if h.is_empty() {
                continue;
            }
            let stem = format!("{}.{}{}", self.stage, metric, suffix);
            let hgrm = dir.join(format!("{stem}.hgrm"));
            std::fs::write(&hgrm, percentile_text(h, 1.0))?;
            let hdr = dir.join(format!("{stem}.hdr"));
            let mut bytes = Vec::new();
            V2Serializer::new()
                .serialize(h, &mut bytes)
                .map_err(|e| std::io::Error::other(format!("{e:?}")))?;
            std::fs::File::create(&hdr)?.write_all(&bytes)?;
            written.push(hgrm);
            written.push(hdr);
        }
        if let Some(spans) = self.spans.write(dir, self.stage, suffix)? {
            written.push(spans);
        }
        Ok(written)
    }
}

/// Reads a histogram written by [`LatencyRecorder::write_all`].
pub fn read_histogram(path: &Path) -> std::io::Result<Histogram<u64>> {
    let bytes = std::fs::read(path)?;
    Deserializer::new()
        .deserialize(&mut bytes.as_slice())
        .map_err(|e| std::io::Error::other(format!("{}: {e:?}", path.display())))
}

/// The Java HdrHistogram `outputPercentileDistribution` text (5 ticks per half distance),
/// values divided by `scale` (1.0 keeps µs).
pub fn percentile_text(h: &Histogram<u64>, scale: f64) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{:>12} {:>14} {:>10} {:>14}\n\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    ));
    let mut last_count = 0;
    for v in h.iter_quantiles(5) {
        let q = v.quantile_iterated_to();
        let value = v.value_iterated_to() as f64 / scale;
        let count = v.count_since_last_iteration() + last_count;
        last_count = count;
        if q < 1.0 {
            out.push_str(&format!(
                "{value:>12.3} {q:>2.12} {count:>10} {:>14.2}\n",
                1.0 / (1.0 - q)
            ));
        } else {
            out.push_str(&format!("{value:>12.3} {q:>2.12} {count:>10}\n"));
        }
    }
    out.push_str(&format!(
        "#[Mean    = {:>12.3}, StdDeviation   = {:>12.3}]\n",
        h.mean() / scale,
        h.stdev() / scale
    ));
    out.push_str(&format!(
        "#[Max     = {:>12.3}, Total count    = {:>12}]\n",
        h.max() as f64 / scale,
        h.len()
    ));
    out.push_str(&format!(
        "#[Buckets = {:>12}, SubBuckets     = {:>12}]\n",
        h.buckets(),
        h.distinct_values()
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_of_a_periodic_loop_counts_every_cycle_it_swallowed() {
        let mut rec = LatencyRecorder::new("loop", &["late"]);
        for _ in 0..100 {
            rec.record_periodic_us(0, 50, 1000);
        }
        // One wake-up 10 ms late: 10 cycles of a 1 ms loop did not run in time.
        rec.record_periodic_us(0, 10_000, 1000);
        let h = rec.histogram(0).unwrap();
        assert_eq!(h.len(), 110);
        assert_eq!(h.count_between(900, 10_100), 10);
    }

    #[test]
    fn written_histograms_read_back_equal_and_merge() {
        let dir = std::env::temp_dir().join(format!("pcag-lat-{}", std::process::id()));
        let mut rec = LatencyRecorder::new("stage", &["a", "b"]);
        for us in [10, 20, 30, 4000] {
            rec.record_us(0, us);
        }
        let files = rec.write_all(&dir, "").unwrap();
        assert_eq!(files.len(), 2, "empty histogram b is not written");
        let back = read_histogram(&dir.join("stage.a.hdr")).unwrap();
        assert_eq!(back.len(), 4);
        assert_eq!(back.max(), rec.histogram(0).unwrap().max());
        let mut merged = new_histogram();
        merged.add(&back).unwrap();
        merged.add(&back).unwrap();
        assert_eq!(merged.len(), 8);
        let text = std::fs::read_to_string(dir.join("stage.a.hgrm")).unwrap();
        assert!(text.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)"));
        assert!(
            text.contains("#[Max     =     4001.000") || text.contains("#[Max     =     4000.000")
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}
