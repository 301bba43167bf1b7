#![no_main]
//! Any bytes as a log file: read (whole or up to the damage) or refused, never a panic or
//! an abort; and the points it gives can be re-derived.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut file = b"\x89MCAP0\r\n".to_vec();
    file.extend_from_slice(data);
    for bytes in [data, &file[..]] {
        if let Ok(log) = cablecal_log::reader::read_log(bytes, true) {
            let _ = cablecal_log::reader::rederive(&log);
        }
    }
});
