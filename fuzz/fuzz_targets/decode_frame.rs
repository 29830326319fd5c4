//! `cargo +nightly fuzz run decode_frame`: the bridge frame decoder must never panic, and any
//! frame it accepts must re-encode to the very same bytes. It starts from the committed seeds in
//! `fuzz/corpus/decode_frame/seed-*`; `tests/fuzz_corpus.rs` replays that directory
//! (and `fuzz/artifacts/decode_frame/`) with the same check on the stable toolchain.
#![no_main]

use libfuzzer_sys::fuzz_target;
use microassist_hardware::protocol::{MAX_FRAME_LEN, decode_frame, encode_frame};

fuzz_target!(|data: &[u8]| {
    if let Ok(frame) = decode_frame(data) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&frame, &mut buf).expect("a decoded frame fits the buffer");
        assert_eq!(
            &buf[..n],
            data,
            "decode → encode is the identity on accepted frames"
        );
    }
});
