//! Replays the committed fuzz corpora (`fuzz/corpus/engine/`, `fuzz/corpus/bodies/`) and their
//! regressions through the same harness as `cargo fuzz run engine` / `bodies`: every input
//! must end in `Ok` or a typed error.

extern crate _engine;

#[path = "../fuzz/harness.rs"]
mod harness;

#[test]
fn every_corpus_input_ends_in_ok_or_a_typed_error() {
    replay("engine", harness::run);
}

#[test]
fn every_two_body_corpus_input_ends_in_ok_or_a_typed_error() {
    replay("bodies", harness::run_bodies);
}

fn replay(target: &str, run: fn(&[u8])) {
    // SKINTOUCH_FUZZ_CORPUS replays another folder (say, libFuzzer's working corpus).
    let folder = match std::env::var_os("SKINTOUCH_FUZZ_CORPUS") {
        Some(folder) => std::path::PathBuf::from(folder),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus").join(target),
    };
    let mut inputs: Vec<_> = std::fs::read_dir(&folder)
        .unwrap_or_else(|e| panic!("{}: {e}", folder.display()))
        .map(|entry| entry.expect("corpus entry").path())
        .collect();
    inputs.sort();
    assert!(!inputs.is_empty(), "no corpus in {}", folder.display());
    for path in inputs {
        let data = std::fs::read(&path).expect("corpus file");
        let outcome = std::panic::catch_unwind(|| run(&data));
        assert!(outcome.is_ok(), "{} panics the engine", path.display());
    }
}
