//! A publisher's pool faulted in at start: all of it, unseen by its consumers, and the pool
//! serves as before.

use runtime::ipc::{DomainCleanup, Ipc};
use wire::services::MAP_SNAPSHOT;
use wire::MapSnapshot;

#[test]
fn the_map_pool_is_faulted_in_without_a_sample_reaching_a_consumer() {
    let cleanup = DomainCleanup::new(format!("pcag_pf_{}_", std::process::id()));
    let ipc = Ipc::open(cleanup.prefix(), "integrator").unwrap();
    let maps = ipc.outbox::<MapSnapshot>(&MAP_SNAPSHOT).unwrap();
    let inbox = ipc.inbox::<MapSnapshot>(&MAP_SNAPSHOT).unwrap();
    let bytes = maps
        .prefault()
        .expect("the pool faulted in (MADV_POPULATE_WRITE needs Linux 5.14)");
    // The pool holds a sample for every subscriber's buffer and borrow, the history and the
    // loan: several maps.
    let sample = std::mem::size_of::<MapSnapshot>();
    assert!(bytes >= 4 * sample, "{bytes} bytes for samples of {sample}");
    assert!(
        inbox.receive().unwrap().is_none(),
        "the loaned sample was sent"
    );
    assert_eq!(maps.sent(), 0);
    // The loan went back to the pool: sending works as before.
    maps.send_with(|m| m.header.episode = 7).unwrap();
    let got = inbox.receive().unwrap().expect("the map sent");
    assert_eq!(got.header.episode, 7);
}
