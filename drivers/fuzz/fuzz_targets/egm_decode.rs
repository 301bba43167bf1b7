#![no_main]
//! Any datagram: decoded or refused, never a panic.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = abb_egm::decode_robot(data);
});
