#![no_main]
//! Any bytes on the serial line: a reply, an exception, noise or "need more", never a panic.
use drawstring::rtu::{Expect, parse_reply, parse_request};
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = parse_reply(
        data,
        &Expect::Registers {
            slave: 1,
            function: 3,
            count: 2,
        },
    );
    let _ = parse_reply(
        data,
        &Expect::Echo {
            slave: 1,
            address: 8,
            value: 1,
        },
    );
    let _ = parse_request(data);
});
