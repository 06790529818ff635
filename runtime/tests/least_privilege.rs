//! Least privilege on the shared memory: one writer per stream, and files only the run's user
//! can open.

use runtime::ipc::{leftover_files, restrict_to_owner, DomainCleanup, Ipc};
use std::os::unix::fs::PermissionsExt;
use wire::services::{ALL_STREAMS, MAP_SNAPSHOT, STAGE_STATUS, TWIST_CMD};
use wire::{MapSnapshot, StageStatus, TwistCmd};

fn prefix(test: &str) -> String {
    format!("pcag_lp_{test}_{}_", std::process::id())
}

#[test]
fn a_second_publisher_of_a_stream_is_refused_and_a_replacement_is_not() {
    let cleanup = DomainCleanup::new(prefix("pub"));
    let first = Ipc::open(cleanup.prefix(), "controller").unwrap();
    let rogue = Ipc::open(cleanup.prefix(), "rogue").unwrap();
    let commands = first.outbox::<TwistCmd>(&TWIST_CMD).unwrap();
    assert!(
        rogue.outbox::<TwistCmd>(&TWIST_CMD).is_err(),
        "a second live publisher of {} was accepted",
        TWIST_CMD.spec.name
    );
    // Once the first is gone, its replacement (a restarted process) gets the slot.
    drop(commands);
    assert!(rogue.outbox::<TwistCmd>(&TWIST_CMD).is_ok());
    // Every stage publishes its status.
    let _a = first.outbox::<StageStatus>(&STAGE_STATUS).unwrap();
    let _b = rogue.outbox::<StageStatus>(&STAGE_STATUS).unwrap();
    for spec in ALL_STREAMS {
        let expected = if spec.name == STAGE_STATUS.spec.name {
            12
        } else {
            1
        };
        assert_eq!(spec.max_publishers, expected, "{}", spec.name);
    }
}

#[test]
fn shared_memory_files_are_for_the_owner_only() {
    let cleanup = DomainCleanup::new(prefix("perm"));
    let ipc = Ipc::open(cleanup.prefix(), "launcher").unwrap();
    // What the launcher does after creating its node: iceoryx2 leaves the domain's node
    // counter world-writable.
    let tightened = restrict_to_owner(cleanup.prefix()).unwrap();
    assert!(
        tightened
            .iter()
            .all(|p| p.to_string_lossy().ends_with(".global_mgmt")),
        "{tightened:?}"
    );
    let maps = ipc.outbox::<MapSnapshot>(&MAP_SNAPSHOT).unwrap();
    let _inbox = ipc.inbox::<MapSnapshot>(&MAP_SNAPSHOT).unwrap();
    let files: Vec<_> = leftover_files(cleanup.prefix())
        .into_iter()
        .filter(|p| p.starts_with("/dev/shm"))
        .collect();
    assert!(!files.is_empty(), "no shared memory of the run in /dev/shm");
    for f in &files {
        let mode = std::fs::metadata(f).unwrap().permissions().mode();
        assert_eq!(
            mode & 0o077,
            0,
            "{} is open to group or others (mode {:o})",
            f.display(),
            mode & 0o777
        );
    }
    drop(maps);
}
