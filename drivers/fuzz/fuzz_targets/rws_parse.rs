#![no_main]
//! Any response body or challenge header: parsed or refused, never a panic.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let _ = abb_rws::resource::joint_target(&text);
    let _ = abb_rws::resource::execution_state(&text);
    let _ = abb_rws::resource::symbol_value(&text);
    let _ = abb_rws::resource::parse_jointtarget_literal(&text);
    let _ = abb_rws::digest::Challenge::parse(&text);
    let _ = abb_rws::resource::form_decode(&text);
});
