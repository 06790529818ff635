//! Two-way fork–join on scoped threads, for the integration pass and the map's publication.

/// Runs `there` on a scoped second thread (with subnormals flushed, as on the caller's) and
/// `here` on the calling thread; returns both results once both are done. The scope joins the
/// second thread even when `here` panics, so nothing it borrows is freed while it runs.
pub(crate) fn join<A: Send, B>(
    there: impl FnOnce() -> A + Send,
    here: impl FnOnce() -> B,
) -> (A, B) {
    std::thread::scope(|scope| {
        let helper = scope.spawn(|| {
            let _flush = crate::subnormal::FlushSubnormals::new();
            there()
        });
        let b = here();
        let a = match helper.join() {
            Ok(a) => a,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        (a, b)
    })
}
