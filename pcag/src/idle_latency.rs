//! The launcher's request that the CPUs stay out of deep idle states for a run
//! (`[host] cpu_dma_latency_us`, [`runtime::idle_latency`]).

use runtime::idle_latency::IdleLatencyRequest;
use serde_json::{json, Value};

/// Holds the request for `limit_us` µs (−1: none) and says so on stderr; the request (dropped
/// at the run's end) and what became of it for `run.json`: what was asked, whether the kernel
/// holds it, and why not. A refusal is a warning: the run goes on without it.
pub fn hold_for_run(limit_us: i32) -> (Option<IdleLatencyRequest>, Value) {
    if limit_us < 0 {
        return (None, json!({ "requested_us": limit_us, "held": false }));
    }
    match IdleLatencyRequest::hold(limit_us) {
        Ok(request) => {
            eprintln!(
                "pcag: CPU wake-up latency held at {limit_us} µs for the run ({})",
                runtime::idle_latency::DEVICE
            );
            (
                Some(request),
                json!({ "requested_us": limit_us, "held": true }),
            )
        }
        Err(error) => {
            eprintln!("pcag: warning: {error}; the CPUs may idle in deep states");
            (
                None,
                json!({ "requested_us": limit_us, "held": false, "error": error }),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_request_is_made_unless_asked() {
        let (request, report) = hold_for_run(-1);
        assert!(request.is_none());
        assert_eq!(report, json!({ "requested_us": -1, "held": false }));
    }

    #[test]
    fn a_request_is_held_or_its_refusal_reported() {
        let (request, report) = hold_for_run(0);
        assert_eq!(report["requested_us"], 0);
        assert_eq!(report["held"], request.is_some());
        match request {
            Some(_) => assert_eq!(runtime::idle_latency::current_us(), Ok(0)),
            None => assert!(
                report["error"]
                    .as_str()
                    .is_some_and(|e| e.contains(runtime::idle_latency::DEVICE)),
                "{report}"
            ),
        }
    }
}
