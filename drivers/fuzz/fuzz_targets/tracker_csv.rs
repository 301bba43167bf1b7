#![no_main]
//! Any bytes as a tracker export read through the UR10 mapping, and as a mapping file:
//! read or refused with a message, never a panic.
const MAPPING: &str = include_str!("../../../config/mappings/ipa-ur10-tracker.toml");

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    use cablecal_core::input::tracker_csv::{Mapping, parse_tracker_csv};
    let text = String::from_utf8_lossy(data);
    let mapping = Mapping::parse(MAPPING, "mapping").expect("the shipped mapping parses");
    let limits = [(-360.0, 360.0); 6];
    let _ = parse_tracker_csv(&text, "fuzz.csv", &mapping, &limits, "f");
    if let Ok(m) = Mapping::parse(&text, "fuzz.toml") {
        let _ = parse_tracker_csv("a;b\n1;2\n", "x.csv", &m, &[], "f");
    }
});
