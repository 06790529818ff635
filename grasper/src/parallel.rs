//! Work over a slice cut into contiguous runs, one per thread, results in the slice's order.

/// `f` of each contiguous run of `items`, in order, on up to `threads` threads (this one among
/// them), each run at least `min_per_run` long (fewer threads if `items` is short). The runs,
/// and so the results, depend on `threads`; callers whose results must not depend on it join
/// them in order.
pub fn in_runs<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    min_per_run: usize,
    f: impl Fn(&[T]) -> R + Sync,
) -> Vec<R> {
    let threads = threads.min(items.len() / min_per_run.max(1)).max(1);
    if threads == 1 {
        return vec![f(items)];
    }
    let mut runs = items.chunks(items.len().div_ceil(threads));
    let own = runs.next().unwrap_or_default();
    let f = &f;
    std::thread::scope(|scope| {
        let others: Vec<_> = runs.map(|r| scope.spawn(move || f(r))).collect();
        let mut results = vec![f(own)];
        results.extend(
            others
                .into_iter()
                .map(|h| h.join().expect("a worker thread panicked")),
        );
        results
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_cover_the_items_in_order_and_respect_the_minimum() {
        let items: Vec<u32> = (0..10).collect();
        let runs = in_runs(&items, 3, 2, |r| r.to_vec());
        assert_eq!(runs.len(), 3);
        assert_eq!(runs.concat(), items);
        // Too short for two runs of 6.
        assert_eq!(in_runs(&items, 3, 6, |r| r.len()), [10]);
        assert_eq!(in_runs(&items[..0], 4, 1, |r| r.len()), [0]);
    }
}
