//! Every reader survives a fixed, seeded set of mutated inputs: no panic,
//! and nothing it accepts breaks its promises (see the crate docs). The long
//! runs (10 minutes a reader) are `cargo run --release -p art-fuzz`.

use art_fuzz::{run, Budget, Reader};
use std::time::Duration;

#[test]
fn every_reader_survives_seeded_mutations() {
    let failures = tempfile::tempdir().expect("tmp");
    for reader in Reader::ALL {
        let cases = if reader == Reader::Safetensors { 60 } else { 300 };
        let budget = Budget { cases, time: Duration::from_secs(600) };
        let r = run(reader, 0, budget, failures.path()).expect("fuzz");
        assert_eq!(r.cases, cases, "{}", reader.name());
        assert!(r.failures.is_empty(), "{}: {:?}", reader.name(), r.failures);
        assert!(r.refused > 0, "{}: the mutations never broke a file", reader.name());
        assert!(r.accepted > 0, "{}: the seed corpus never parsed", reader.name());
    }
}
