//! Replays the committed fuzz corpus (`fuzz/corpus/decoder`) through the decoder with the same
//! checks as the fuzz target, so every input the fuzzer kept stays a regression test.

use drivers::test_support::check_decoder_invariants;

#[test]
fn fuzz_corpus_replays_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/decoder");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 20, "corpus has {} files", files.len());
    let (mut items, mut sentences) = (0, 0);
    for f in &files {
        let data = std::fs::read(f).unwrap();
        let (i, s) = check_decoder_invariants(&data);
        items += i;
        sentences += s;
    }
    // the seeds hold valid sentences and errors of every class
    assert!(sentences >= 20, "{sentences} sentences");
    assert!(items > sentences, "{items} items");
}

#[test]
fn the_ojw_seed_decodes_at_every_chunk_size() {
    let line = b"$OJW,4*4A\r\n";
    for head in 0..=255u8 {
        let mut data = vec![head];
        data.extend_from_slice(line);
        assert_eq!(check_decoder_invariants(&data), (1, 1), "head {head}");
    }
}
