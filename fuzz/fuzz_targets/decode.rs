//! The device decoder on arbitrary bytes: never a panic; what decodes is valid and
//! re-encodes to the same pattern.
#![no_main]

use libfuzzer_sys::fuzz_target;
use myostim_core::device::{decode, encode};

fuzz_target!(|data: &[u8]| {
    if let Ok(p) = decode(data) {
        let mut buf = [0u8; 32 * 1024];
        let n = encode(&p, &mut buf).expect("a decoded pattern re-encodes");
        assert_eq!(decode(&buf[..n]).as_ref(), Ok(&p));
    }
});
