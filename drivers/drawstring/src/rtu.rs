//! Modbus RTU framing, both sides, as pure functions over byte slices: CRC-16/MODBUS,
//! requests for FC03/FC04 (read) and FC06 (write single register), and an incremental
//! reply parser that says exactly how many bytes it skipped and why.

/// CRC-16/MODBUS (init 0xFFFF, reflected polynomial 0xA001); sent low byte first.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= u16::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xA001
            } else {
                crc >> 1
            };
        }
    }
    crc
}

/// Appends the CRC of `frame` to it.
pub fn seal(mut frame: Vec<u8>) -> Vec<u8> {
    let crc = crc16(&frame);
    frame.extend_from_slice(&crc.to_le_bytes());
    frame
}

/// Whether the last two bytes of `frame` are the CRC of the rest.
pub fn crc_ok(frame: &[u8]) -> bool {
    frame.len() >= 4 && crc16(&frame[..frame.len() - 2]).to_le_bytes() == frame[frame.len() - 2..]
}

/// Read holding (0x03) or input (0x04) registers.
pub fn read_request(slave: u8, function: u8, address: u16, count: u16) -> Vec<u8> {
    let mut f = vec![slave, function];
    f.extend_from_slice(&address.to_be_bytes());
    f.extend_from_slice(&count.to_be_bytes());
    seal(f)
}

/// Write single register (0x06).
pub fn write_single_request(slave: u8, address: u16, value: u16) -> Vec<u8> {
    let mut f = vec![slave, 0x06];
    f.extend_from_slice(&address.to_be_bytes());
    f.extend_from_slice(&value.to_be_bytes());
    seal(f)
}

/// What the client expects back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expect {
    /// FC03/FC04 reply with this many registers.
    Registers { slave: u8, function: u8, count: u16 },
    /// FC06 echo of the request.
    Echo { slave: u8, address: u16, value: u16 },
}

impl Expect {
    fn slave(&self) -> u8 {
        match *self {
            Expect::Registers { slave, .. } | Expect::Echo { slave, .. } => slave,
        }
    }

    fn function(&self) -> u8 {
        match *self {
            Expect::Registers { function, .. } => function,
            Expect::Echo { .. } => 0x06,
        }
    }

    fn length(&self) -> usize {
        match *self {
            Expect::Registers { count, .. } => 5 + 2 * count as usize,
            Expect::Echo { .. } => 8,
        }
    }
}

/// Outcome of parsing the bytes received so far.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parsed {
    /// Not enough bytes yet; `skipped` bytes at the front were not part of any reply.
    Incomplete { skipped: usize },
    /// A valid reply: register values (empty for an echo).
    Registers {
        skipped: usize,
        values: Vec<u16>,
        used: usize,
    },
    /// A valid exception reply with its code.
    Exception {
        skipped: usize,
        code: u8,
        used: usize,
    },
    /// A frame of the right shape whose CRC is wrong (the whole frame is consumed).
    BadCrc { skipped: usize, used: usize },
}

/// The reply to `expect` at the start of `b` (`skipped` bytes into the buffer), once its
/// slave, function and byte count have been checked: incomplete, damaged, or whole.
fn whole_frame(b: &[u8], skipped: usize, expect: &Expect) -> Parsed {
    let len = expect.length();
    if b.len() < len {
        return Parsed::Incomplete { skipped };
    }
    let frame = &b[..len];
    if !crc_ok(frame) {
        return Parsed::BadCrc {
            skipped,
            used: skipped + len,
        };
    }
    let values = match *expect {
        Expect::Registers { count, .. } => (0..count as usize)
            .map(|k| u16::from_be_bytes([frame[3 + 2 * k], frame[4 + 2 * k]]))
            .collect(),
        Expect::Echo { address, value, .. } => {
            if frame[2..6] != [address.to_be_bytes(), value.to_be_bytes()].concat()[..] {
                return Parsed::BadCrc {
                    skipped,
                    used: skipped + len,
                };
            }
            Vec::new()
        }
    };
    Parsed::Registers {
        skipped,
        values,
        used: skipped + len,
    }
}

/// Parses the reply to `expect` from `buf`. Bytes that cannot start the expected reply
/// (wrong slave, wrong function, wrong byte count) are skipped one at a time and counted.
pub fn parse_reply(buf: &[u8], expect: &Expect) -> Parsed {
    let mut skipped = 0;
    while skipped < buf.len() {
        let b = &buf[skipped..];
        if b[0] != expect.slave() {
            skipped += 1;
            continue;
        }
        if b.len() < 2 {
            return Parsed::Incomplete { skipped };
        }
        let fc = b[1];
        if fc == expect.function() | 0x80 {
            if b.len() < 5 {
                return Parsed::Incomplete { skipped };
            }
            if crc_ok(&b[..5]) {
                return Parsed::Exception {
                    skipped,
                    code: b[2],
                    used: skipped + 5,
                };
            }
            skipped += 1;
            continue;
        }
        if fc != expect.function() {
            skipped += 1;
            continue;
        }
        if let Expect::Registers { count, .. } = expect {
            if b.len() < 3 {
                return Parsed::Incomplete { skipped };
            }
            if b[2] as usize != 2 * *count as usize {
                skipped += 1;
                continue;
            }
        }
        return whole_frame(b, skipped, expect);
    }
    Parsed::Incomplete { skipped }
}

/// A request as a device sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceRequest {
    Read {
        slave: u8,
        function: u8,
        address: u16,
        count: u16,
    },
    WriteSingle {
        slave: u8,
        address: u16,
        value: u16,
    },
}

/// Device side: finds the next complete 8-byte request (FC03, FC04 or FC06) in `buf`.
/// Returns the request (if any) and how many bytes were consumed (skipped noise included).
pub fn parse_request(buf: &[u8]) -> (Option<DeviceRequest>, usize) {
    let mut start = 0;
    while buf.len() - start >= 8 {
        let f = &buf[start..start + 8];
        if matches!(f[1], 0x03 | 0x04 | 0x06) && crc_ok(f) {
            let a = u16::from_be_bytes([f[2], f[3]]);
            let v = u16::from_be_bytes([f[4], f[5]]);
            let req = if f[1] == 0x06 {
                DeviceRequest::WriteSingle {
                    slave: f[0],
                    address: a,
                    value: v,
                }
            } else {
                DeviceRequest::Read {
                    slave: f[0],
                    function: f[1],
                    address: a,
                    count: v,
                }
            };
            return (Some(req), start + 8);
        }
        start += 1;
    }
    (None, start)
}

/// Device side: a read reply.
pub fn read_reply(slave: u8, function: u8, values: &[u16]) -> Vec<u8> {
    let mut f = vec![slave, function, (2 * values.len()) as u8];
    for v in values {
        f.extend_from_slice(&v.to_be_bytes());
    }
    seal(f)
}

/// Device side: an exception reply.
pub fn exception_reply(slave: u8, function: u8, code: u8) -> Vec<u8> {
    seal(vec![slave, function | 0x80, code])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_matches_the_standard_test_vector() {
        assert_eq!(
            read_request(1, 3, 0, 2),
            vec![0x01, 0x03, 0x00, 0x00, 0x00, 0x02, 0xC4, 0x0B]
        );
        let reply = [0x01, 0x03, 0x04, 0x00, 0x01, 0xE2, 0x40, 0xE2, 0xA3];
        assert!(crc_ok(&reply));
        let exp = Expect::Registers {
            slave: 1,
            function: 3,
            count: 2,
        };
        assert_eq!(
            parse_reply(&reply, &exp),
            Parsed::Registers {
                skipped: 0,
                values: vec![0x0001, 0xE240],
                used: 9
            }
        );
    }

    #[test]
    fn skips_and_counts_garbage_before_a_reply() {
        let exp = Expect::Registers {
            slave: 1,
            function: 3,
            count: 2,
        };
        let mut buf = vec![0xAA, 0x01, 0x55, 0x01, 0x03, 0x07];
        buf.extend_from_slice(&read_reply(1, 3, &[7, 9]));
        match parse_reply(&buf, &exp) {
            Parsed::Registers {
                skipped,
                values,
                used,
            } => {
                assert_eq!((skipped, values, used), (6, vec![7, 9], buf.len()));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn partial_bad_crc_and_exception_replies() {
        let exp = Expect::Registers {
            slave: 1,
            function: 4,
            count: 2,
        };
        let good = read_reply(1, 4, &[1, 2]);
        assert_eq!(
            parse_reply(&good[..5], &exp),
            Parsed::Incomplete { skipped: 0 }
        );
        let mut bad = good.clone();
        bad[4] ^= 0xFF;
        assert_eq!(
            parse_reply(&bad, &exp),
            Parsed::BadCrc {
                skipped: 0,
                used: 9
            }
        );
        let ex = exception_reply(1, 4, 2);
        assert_eq!(
            parse_reply(&ex, &exp),
            Parsed::Exception {
                skipped: 0,
                code: 2,
                used: 5
            }
        );
        let other_slave = read_reply(2, 4, &[1, 2]);
        assert!(matches!(
            parse_reply(&other_slave, &exp),
            Parsed::Incomplete { .. }
        ));
    }

    #[test]
    fn device_side_finds_requests_in_noise() {
        let mut buf = vec![0x13, 0x37];
        buf.extend_from_slice(&read_request(5, 4, 10, 2));
        let (req, used) = parse_request(&buf);
        assert_eq!(
            req,
            Some(DeviceRequest::Read {
                slave: 5,
                function: 4,
                address: 10,
                count: 2
            })
        );
        assert_eq!(used, buf.len());
        let (req, _) = parse_request(&write_single_request(1, 8, 1));
        assert_eq!(
            req,
            Some(DeviceRequest::WriteSingle {
                slave: 1,
                address: 8,
                value: 1
            })
        );
    }
}

#[cfg(test)]
mod random_input {
    use super::*;

    /// A deterministic stand-in for the fuzz target in `drivers/fuzz`: random bytes on the
    /// line are parsed as a reply, an exception, noise or "need more", never a panic, and
    /// never consume more than they were given.
    #[test]
    fn random_line_bytes_never_panic() {
        let mut state = 99u64;
        for len in 0..3000usize {
            let bytes: Vec<u8> = (0..len % 64)
                .map(|_| {
                    state = state
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1);
                    (state >> 33) as u8 & 0x0F
                })
                .collect();
            for exp in [
                Expect::Registers {
                    slave: 1,
                    function: 3,
                    count: 2,
                },
                Expect::Echo {
                    slave: 1,
                    address: 8,
                    value: 1,
                },
            ] {
                match parse_reply(&bytes, &exp) {
                    Parsed::Incomplete { skipped } => assert!(skipped <= bytes.len()),
                    Parsed::Registers { used, .. }
                    | Parsed::Exception { used, .. }
                    | Parsed::BadCrc { used, .. } => {
                        assert!(used <= bytes.len())
                    }
                }
            }
            let (_, used) = parse_request(&bytes);
            assert!(used <= bytes.len());
        }
    }
}
