//! Replays the committed receiver fuzz corpus (`fuzz/corpus/receiver`) through the receiver
//! decoder with the same checks as the fuzz target, so every input the fuzzer kept stays a
//! regression test (as `fuzz_corpus.rs` does for the sentence decoder).

use drivers::receiver::check_receiver_invariants as run_one;

#[test]
fn receiver_fuzz_corpus_replays_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/receiver");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 20, "corpus has {} files", files.len());
    let (mut items, mut detections) = (0, 0);
    for f in &files {
        let data = std::fs::read(f).unwrap();
        let (i, d) = run_one(&data);
        items += i;
        detections += d;
    }
    // the seeds hold valid detections and errors of every class
    eprintln!("{items} items, {detections} detections");
    assert!(detections >= 60, "{detections} detections");
    assert!(items >= detections + 15, "{items} items");
}

#[test]
fn the_full_seed_decodes_at_every_chunk_size_and_line_limit() {
    let line = b"$CRDET,141503.25,020326,4711,120.0,38.4,21.5*4D\r\n";
    for head in 0..=255u8 {
        let mut data = vec![head];
        data.extend_from_slice(line);
        // a limit of 16 bytes makes it overlong; every other limit takes it
        let expected = if head % 4 == 0 { (1, 0) } else { (1, 1) };
        assert_eq!(run_one(&data), expected, "head {head}");
    }
}
