//! LZ4 frames (the MCAP `lz4` chunk compression) decoded with one liblz4 context kept from chunk
//! to chunk. The lz4 crate's `Decoder` makes a context and its block buffers per frame, and our
//! chunks are a few kB each (closed every half second), so that set-up and its page faults cost
//! more than the decompression.

use lz4_sys::{
    size_t, LZ4FDecompressOptions, LZ4FDecompressionContext, LZ4F_createDecompressionContext,
    LZ4F_decompress, LZ4F_freeDecompressionContext, LZ4F_getErrorName, LZ4F_isError,
    LZ4F_resetDecompressionContext, LZ4F_VERSION,
};

/// A liblz4 frame decompression context.
pub(super) struct Lz4Frames {
    ctx: LZ4FDecompressionContext,
}

/// liblz4's name for an error code.
fn error_name(code: size_t) -> String {
    // SAFETY: LZ4F_getErrorName returns a static NUL-terminated string for any code.
    let name = unsafe { std::ffi::CStr::from_ptr(LZ4F_getErrorName(code)) };
    name.to_string_lossy().into_owned()
}

impl Lz4Frames {
    pub fn new() -> Result<Lz4Frames, String> {
        let mut ctx = LZ4FDecompressionContext(std::ptr::null_mut());
        // SAFETY: liblz4 writes a new context into `ctx` or returns an error code.
        let code = unsafe { LZ4F_createDecompressionContext(&mut ctx, LZ4F_VERSION) };
        // SAFETY: LZ4F_isError only reads the code.
        if unsafe { LZ4F_isError(code) } != 0 {
            return Err(format!("lz4 context: {}", error_name(code)));
        }
        Ok(Lz4Frames { ctx })
    }

    /// Decompresses the one whole frame `frame` into `out` (cleared first), which must come to
    /// exactly `size` bytes: a frame that is cut short, corrupt, followed by bytes, or that
    /// decompresses to another length is an error. `frame_checksum` false skips the frame's own
    /// content checksum, for a chunk whose CRC the caller checks anyway.
    pub fn decompress(
        &mut self,
        frame: &[u8],
        size: usize,
        frame_checksum: bool,
        out: &mut Vec<u8>,
    ) -> Result<(), String> {
        out.clear();
        // One byte of room more than declared shows a frame that decompresses too long.
        out.reserve(size + 1);
        let capacity = size + 1;
        // liblz4 (1.9.4 on) reads the first reserved word as skipChecksums
        let options = LZ4FDecompressOptions {
            stable_dst: 1,
            reserved: [u32::from(!frame_checksum), 0, 0],
        };
        let (mut read, mut written) = (0usize, 0usize);
        loop {
            let mut src_len: size_t = frame.len() - read;
            let mut dst_len: size_t = capacity - written;
            // SAFETY: the context is live; src is `src_len` readable bytes of `frame`, dst is
            // `dst_len` writable bytes of `out`'s reserved capacity; liblz4 writes at most
            // `dst_len` bytes there and reports how many it read and wrote.
            let hint = unsafe {
                LZ4F_decompress(
                    self.ctx,
                    out.as_mut_ptr().add(written),
                    &mut dst_len,
                    frame.as_ptr().add(read),
                    &mut src_len,
                    &options,
                )
            };
            // SAFETY: LZ4F_isError only reads the code.
            if unsafe { LZ4F_isError(hint) } != 0 {
                // SAFETY: the context is live; a failed one must be reset before reuse.
                unsafe { LZ4F_resetDecompressionContext(self.ctx) };
                return Err(format!("lz4: {}", error_name(hint)));
            }
            read += src_len;
            written += dst_len;
            if hint == 0 {
                break;
            }
            if written == capacity || (src_len == 0 && dst_len == 0) || read == frame.len() {
                // SAFETY: as above; the frame is abandoned.
                unsafe { LZ4F_resetDecompressionContext(self.ctx) };
                let why = if written == capacity {
                    format!("decompresses past the {size} bytes the chunk says")
                } else {
                    format!("cut short after {read} of {} bytes", frame.len())
                };
                return Err(format!("lz4 frame {why}"));
            }
        }
        // SAFETY: liblz4 initialised the first `written` (<= capacity) bytes.
        unsafe { out.set_len(written) };
        if written != size {
            return Err(format!(
                "lz4 frame decompresses to {written} bytes, the chunk says {size}"
            ));
        }
        if read != frame.len() {
            return Err(format!(
                "lz4 frame ends at byte {read} of the chunk's {}",
                frame.len()
            ));
        }
        Ok(())
    }
}

impl Drop for Lz4Frames {
    fn drop(&mut self) {
        // SAFETY: the context is live and freed once.
        unsafe { LZ4F_freeDecompressionContext(self.ctx) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn frame(data: &[u8]) -> Vec<u8> {
        let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
        e.write_all(data).unwrap();
        let (out, result) = e.finish();
        result.unwrap();
        out
    }

    #[test]
    fn frames_decode_one_after_another_and_errors_clear() {
        let mut d = Lz4Frames::new().unwrap();
        let mut out = Vec::new();
        for n in [0usize, 1, 100, 70_000, 300_000] {
            let data: Vec<u8> = (0..n).map(|i| (i * 7 % 251) as u8).collect();
            let f = frame(&data);
            d.decompress(&f, n, true, &mut out).unwrap();
            assert_eq!(out, data);
            // a frame longer than declared, and one cut short, are refused...
            if n > 0 {
                let e = d.decompress(&f, n - 1, true, &mut out).unwrap_err();
                assert!(
                    e.contains("past the") || e.contains("the chunk says"),
                    "{e}"
                );
                let e = d
                    .decompress(&f[..f.len() - 1], n, true, &mut out)
                    .unwrap_err();
                assert!(e.contains("cut short") || e.contains("lz4"), "{e}");
            }
            // ...a corrupt one too, and the context works again after each
            let mut bad = f.clone();
            let at = bad.len() / 2;
            bad[at] ^= 0xff;
            let _ = d.decompress(&bad, n, true, &mut out);
            d.decompress(&f, n, true, &mut out).unwrap();
            assert_eq!(out, data);
        }
        // the frame's checksum catches what a skipped one does not
        let mut f = frame(b"checksummed");
        // stored raw (too short to compress): flip a letter of it
        let at = f.windows(11).position(|w| w == b"checksummed").unwrap();
        f[at] ^= 1;
        assert!(d.decompress(&f, 11, true, &mut out).is_err());
        d.decompress(&f, 11, false, &mut out).unwrap();
        assert_ne!(out, b"checksummed");
        let mut trailing = frame(b"abc");
        trailing.push(0);
        assert!(d.decompress(&trailing, 3, true, &mut out).is_err());
    }

    proptest::proptest! {
        /// Any bytes, any declared size: an error or exactly that many bytes, never a panic.
        #[test]
        fn any_bytes_are_an_error_or_a_whole_frame(
            bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..300),
            size in 0usize..2000,
            checksum: bool,
        ) {
            let mut d = Lz4Frames::new().unwrap();
            let mut out = Vec::new();
            // a frame header first, so the bytes reach the block decoder too
            let mut frame = frame(&[]);
            frame.truncate(7);
            frame.extend_from_slice(&bytes);
            for input in [&bytes[..], &frame[..]] {
                if d.decompress(input, size, checksum, &mut out).is_ok() {
                    proptest::prop_assert_eq!(out.len(), size);
                }
            }
        }
    }
}
