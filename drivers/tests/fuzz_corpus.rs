//! Replays the committed fuzz corpus (`fuzz/corpus/decoder`) through the decoder with the same
//! checks as the fuzz target, so every input the fuzzer kept stays a regression test.

use bytes::BytesMut;
use drivers::codec::SentenceCodec;
use drivers::sentence::Sentence;
use tokio_util::codec::Decoder;

/// The fuzz target's body: chunked decode, canonical re-format, counters add up.
/// Returns (items, sentences) decoded.
fn run_one(data: &[u8]) -> (u64, u64) {
    let Some((head, input)) = data.split_first() else {
        return (0, 0);
    };
    let head = *head as usize;
    let chunk = 1 + head % 64;
    let mut codec = SentenceCodec::with_max_line(16 + (head % 4) * 80);
    let mut buf = BytesMut::new();
    let mut items = 0u64;
    let mut check = |d: drivers::codec::Decoded| {
        items += 1;
        if let Ok(s) = d.result {
            let line = s.to_line();
            let again = Sentence::parse(&line)
                .unwrap_or_else(|e| panic!("{line:?} from {:?} does not parse: {e}", d.line));
            assert_eq!(again.to_line(), line);
        }
    };
    for piece in input.chunks(chunk) {
        buf.extend_from_slice(piece);
        while let Some(d) = codec.decode(&mut buf).unwrap() {
            check(d);
        }
    }
    while let Some(d) = codec.decode_eof(&mut buf).unwrap() {
        check(d);
    }
    let c = codec.counters();
    assert_eq!(items, c.sentences + c.errors());
    assert!(buf.is_empty());
    (items, c.sentences)
}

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
        let (i, s) = run_one(&data);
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
        assert_eq!(run_one(&data), (1, 1), "head {head}");
    }
}
