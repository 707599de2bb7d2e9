//! Fuzz target: the framing decoder over arbitrary bytes fed in arbitrary chunks.
#![no_main]

use bytes::BytesMut;
use drivers::codec::SentenceCodec;
use drivers::sentence::Sentence;
use libfuzzer_sys::fuzz_target;
use tokio_util::codec::Decoder;

fuzz_target!(|data: &[u8]| {
    // First byte: chunk size and line limit, so partial reads and small limits are explored.
    let (head, input) = match data.split_first() {
        Some((h, rest)) => (*h as usize, rest),
        None => return,
    };
    let chunk = 1 + head % 64;
    let mut codec = SentenceCodec::with_max_line(16 + (head % 4) * 80);
    let mut buf = BytesMut::new();
    let mut items = 0u64;
    let mut check = |d: drivers::codec::Decoded| {
        items += 1;
        if let Ok(s) = d.result {
            // Formatting is canonical: format, parse, format again gives the same line.
            let line = s.to_line();
            let again = Sentence::parse(&line)
                .unwrap_or_else(|e| panic!("{line:?} from {:?} does not parse: {e}", d.line));
            assert_eq!(again.to_line(), line);
        }
    };
    for piece in input.chunks(chunk) {
        buf.extend_from_slice(piece);
        while let Some(d) = codec.decode(&mut buf).expect("decode never fails") {
            check(d);
        }
    }
    while let Some(d) = codec.decode_eof(&mut buf).expect("decode never fails") {
        check(d);
    }
    let c = codec.counters();
    assert_eq!(items, c.sentences + c.errors());
    assert!(buf.is_empty());
});
