//! Helpers for tests and the fuzz target only, behind the `test-support` feature so they are not
//! part of the public API.

use bytes::BytesMut;

use crate::codec::{Decoded, SentenceCodec};
use crate::sentence::Sentence;

/// The decoder's invariants over arbitrary bytes, shared by the fuzz target and the corpus
/// replay test: the first byte picks the read chunk size and the line limit; every decoded
/// sentence formats canonically (format, parse, format gives the same line); every item is
/// counted; nothing is left buffered. Panics on a violation. Returns (items, sentences).
pub fn check_decoder_invariants(data: &[u8]) -> (u64, u64) {
    let Some((&head, input)) = data.split_first() else {
        return (0, 0);
    };
    let head = head as usize;
    let chunk = 1 + head % 64;
    let mut codec = SentenceCodec::with_max_line(16 + (head % 4) * 80);
    let mut buf = BytesMut::new();
    let mut items = 0u64;
    let mut check = |d: Decoded| {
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
        while let Some(d) = codec.decode_item(&mut buf) {
            check(d);
        }
    }
    while let Some(d) = codec.decode_item_eof(&mut buf) {
        check(d);
    }
    let c = codec.counters();
    assert_eq!(items, c.sentences + c.errors());
    assert!(buf.is_empty());
    (items, c.sentences)
}
