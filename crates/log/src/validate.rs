//! A bounds check of an MCAP file before the `mcap` crate parses it: every length field of
//! every record (top-level and inside chunks) must fit in what encloses it, a chunk's
//! declared uncompressed size must be at most [`MAX_CHUNK_BYTES`] and its records must
//! decompress to exactly that size with the declared CRC. The file is cut before the first
//! record that fails, so that a corrupted file reads like one cut off by a crash: what
//! precedes the damage is kept, and the damage is named by its offset.
//!
//! Without this, one flipped bit in a length field makes the parser allocate what the
//! field says (exabytes) and abort the process.

use std::io::Read;

/// The largest chunk (uncompressed) accepted, bytes. The daemon's chunks are flushed at
/// least once a second and hold well under a megabyte.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// How much of a file is sound.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Checked {
    /// Bytes from the start that hold only whole, sound records.
    pub sound: usize,
    /// The first problem: its byte offset and what is wrong. `None` for a sound file (or
    /// one that merely ends early, between or inside the last record).
    pub problem: Option<(usize, String)>,
}

impl Checked {
    /// The sound part of `bytes` (the file this checked), for an MCAP reader: at least the
    /// magic, so that a reader names a file with nothing sound in it as such.
    pub fn sound_of<'a>(&self, bytes: &'a [u8]) -> &'a [u8] {
        &bytes[..self.sound.max(8.min(bytes.len()))]
    }
}

/// The sound part of `bytes` ([`check`], then [`Checked::sound_of`]): what a reader may be
/// handed, so that a damaged length field never makes it allocate what it claims.
pub fn sound_part(bytes: &[u8]) -> &[u8] {
    check(bytes).sound_of(bytes)
}

/// The fields records are made of.
#[derive(Debug, Clone, Copy)]
enum Field {
    U8,
    U16,
    U32,
    U64,
    /// A u32 length and that many bytes (strings, schema data).
    Bytes32,
    /// A u64 length and that many bytes (attachment data).
    Bytes64,
    /// A u32 byte length and string-to-string entries.
    StringMap,
    /// A u32 byte length and fixed-size entries (the size given).
    Fixed32(usize),
    /// Everything to the end of the record (message data).
    Rest,
}

use Field::*;

/// The layout of each record type (MCAP specification), chunks aside.
fn layout(opcode: u8) -> Option<&'static [Field]> {
    Some(match opcode {
        0x01 => &[Bytes32, Bytes32],
        0x02 => &[U64, U64, U32],
        0x03 => &[U16, Bytes32, Bytes32, Bytes32],
        0x04 => &[U16, U16, Bytes32, Bytes32, StringMap],
        0x05 => &[U16, U32, U64, U64, Rest],
        0x07 => &[U16, Fixed32(16)],
        0x08 => &[U64, U64, U64, U64, Fixed32(10), U64, Bytes32, U64, U64],
        0x09 => &[U64, U64, Bytes32, Bytes32, Bytes64, U32],
        0x0A => &[U64, U64, U64, U64, U64, Bytes32, Bytes32],
        0x0B => &[U64, U16, U32, U32, U32, U32, U64, U64, Fixed32(10)],
        0x0C => &[Bytes32, StringMap],
        0x0D => &[U64, U64, Bytes32],
        0x0E => &[U8, U64, U64],
        0x0F => &[U32],
        _ => return None,
    })
}

/// A cursor over one record's body.
struct Body<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Body<'a> {
    fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8], String> {
        let left = (self.data.len() - self.at) as u64;
        if n > left {
            return Err(format!(
                "{what} of {n} bytes overruns its record ({left} left)"
            ));
        }
        let n = n as usize;
        let out = &self.data[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }

    fn int(&mut self, bytes: u64) -> Result<u64, String> {
        let b = self.take(bytes, "a field")?;
        Ok(b.iter().rev().fold(0u64, |v, &x| (v << 8) | u64::from(x)))
    }

    fn bytes32(&mut self) -> Result<&'a [u8], String> {
        let n = self.int(4)?;
        self.take(n, "a string or byte array")
    }

    fn field(&mut self, f: Field) -> Result<(), String> {
        match f {
            U8 => self.int(1).map(drop),
            U16 => self.int(2).map(drop),
            U32 => self.int(4).map(drop),
            U64 => self.int(8).map(drop),
            Bytes32 => self.bytes32().map(drop),
            Bytes64 => {
                let n = self.int(8)?;
                self.take(n, "a byte array").map(drop)
            }
            StringMap => {
                let n = self.int(4)?;
                let mut map = Body {
                    data: self.take(n, "a map")?,
                    at: 0,
                };
                while map.at < map.data.len() {
                    map.bytes32()?;
                    map.bytes32()?;
                }
                Ok(())
            }
            Fixed32(size) => {
                let n = self.int(4)?;
                if n % size as u64 != 0 {
                    return Err(format!(
                        "an array of {n} bytes is not of {size}-byte entries"
                    ));
                }
                self.take(n, "an array").map(drop)
            }
            Rest => {
                self.at = self.data.len();
                Ok(())
            }
        }
    }
}

/// Checks one record's body against its layout (unknown opcodes are skipped whole, as the
/// specification asks).
fn check_record(opcode: u8, body: &[u8]) -> Result<(), String> {
    if opcode == 0x06 {
        return check_chunk(body);
    }
    let Some(fields) = layout(opcode) else {
        return Ok(());
    };
    let mut b = Body { data: body, at: 0 };
    for &f in fields {
        b.field(f)?;
    }
    Ok(())
}

/// A chunk: its declared size within bounds, its records decompressing to exactly that
/// size with the declared CRC, and every record inside sound.
fn check_chunk(body: &[u8]) -> Result<(), String> {
    let mut b = Body { data: body, at: 0 };
    b.int(8)?;
    b.int(8)?;
    let size = b.int(8)?;
    let crc = b.int(4)? as u32;
    let compression = String::from_utf8_lossy(b.bytes32()?).into_owned();
    let n = b.int(8)?;
    let records = b.take(n, "the chunk's records")?;
    if size > MAX_CHUNK_BYTES {
        return Err(format!(
            "a chunk declares {size} bytes uncompressed (more than {MAX_CHUNK_BYTES})"
        ));
    }
    let data = decompress(&compression, records, size)?;
    if crc != 0 && crc32fast::hash(&data) != crc {
        return Err("a chunk's CRC does not match its contents".into());
    }
    check_records(&data, 0).1.map_or(Ok(()), |(at, why)| {
        Err(format!("inside a chunk, at {at}: {why}"))
    })
}

/// The chunk's records, decompressed to at most `size` bytes; an error unless exactly.
fn decompress(compression: &str, records: &[u8], size: u64) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let limit = size + 1;
    let read = match compression {
        "" => {
            return if records.len() as u64 == size {
                Ok(records.to_vec())
            } else {
                Err(format!(
                    "an uncompressed chunk of {} bytes declares {size}",
                    records.len()
                ))
            };
        }
        "zstd" => zstd::stream::read::Decoder::new(records)
            .and_then(|d| d.take(limit).read_to_end(&mut out)),
        "lz4" => lz4::Decoder::new(records).and_then(|d| d.take(limit).read_to_end(&mut out)),
        other => return Err(format!("a chunk compressed with unknown {other:?}")),
    };
    match read {
        Ok(_) if out.len() as u64 == size => Ok(out),
        Ok(_) => Err(format!(
            "a chunk decompresses to {}{} bytes, not the {size} it declares",
            out.len().min(size as usize),
            if out.len() as u64 > size { "+" } else { "" }
        )),
        Err(e) => Err(format!("a chunk does not decompress: {e}")),
    }
}

/// Walks the records of `data` from `start`: the end of the last sound record, and the
/// first problem (offset, what). A record cut off by the end of `data` is not a problem.
fn check_records(data: &[u8], start: usize) -> (usize, Option<(usize, String)>) {
    let mut at = start;
    while data.len() - at >= 9 {
        let opcode = data[at];
        let len = u64::from_le_bytes(data[at + 1..at + 9].try_into().expect("8 bytes"));
        let left = (data.len() - at - 9) as u64;
        if len > left {
            // Cut off (a crash), or a corrupted length: either way the rest is unusable.
            let problem = (len > left + (64 << 20)).then(|| {
                (
                    at,
                    format!("record of {len} bytes runs past the end of the file"),
                )
            });
            return (at, problem);
        }
        let body = &data[at + 9..at + 9 + len as usize];
        if let Err(why) = check_record(opcode, body) {
            return (at, Some((at, why)));
        }
        at += 9 + len as usize;
    }
    (at, None)
}

/// Checks a whole file (from its leading magic).
pub fn check(bytes: &[u8]) -> Checked {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Checked {
            sound: 0,
            problem: Some((0, "no MCAP magic at the start".into())),
        };
    }
    let (mut sound, problem) = check_records(bytes, MAGIC.len());
    if problem.is_none() && &bytes[sound..] == MAGIC {
        sound = bytes.len(); // the closing magic of a finished file
    }
    Checked { sound, problem }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
        let mut r = vec![opcode];
        r.extend_from_slice(&(body.len() as u64).to_le_bytes());
        r.extend_from_slice(body);
        r
    }

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    fn file(records: &[Vec<u8>]) -> Vec<u8> {
        let mut f = MAGIC.to_vec();
        for r in records {
            f.extend_from_slice(r);
        }
        f
    }

    #[test]
    fn a_sound_file_is_sound_and_a_cut_one_keeps_its_whole_records() {
        let header = record(0x01, &[string("p"), string("lib")].concat());
        let meta = record(0x0C, &[string("run"), 0u32.to_le_bytes().to_vec()].concat());
        let mut f = file(&[header.clone(), meta]);
        assert_eq!(
            check(&f),
            Checked {
                sound: f.len(),
                problem: None
            }
        );
        f.extend_from_slice(MAGIC);
        assert_eq!(
            check(&f),
            Checked {
                sound: f.len(),
                problem: None
            }
        );
        f.truncate(f.len() - MAGIC.len());
        let cut = &f[..f.len() - 3];
        assert_eq!(
            check(cut),
            Checked {
                sound: 8 + header.len(),
                problem: None
            }
        );
    }

    #[test]
    fn a_string_length_beyond_its_record_is_named_by_offset() {
        let header = record(0x01, &[string("p"), string("lib")].concat());
        let mut bad = record(0x0C, &[string("run"), 0u32.to_le_bytes().to_vec()].concat());
        bad[9] = 0xff; // the name's length
        let f = file(&[header.clone(), bad]);
        let c = check(&f);
        assert_eq!(c.sound, 8 + header.len());
        let (at, why) = c.problem.unwrap();
        assert_eq!(at, 8 + header.len());
        assert!(why.contains("overruns"), "{why}");
    }

    #[test]
    fn an_absurd_record_length_is_a_problem_not_an_allocation() {
        let mut r = record(0x05, &[0u8; 30]);
        r[1..9].copy_from_slice(&3_977_867_262_856_147_253u64.to_le_bytes());
        let c = check(&file(&[r]));
        assert_eq!(c.sound, 8);
        assert!(c.problem.unwrap().1.contains("past the end"));
    }

    #[test]
    fn a_chunk_that_declares_too_much_or_the_wrong_crc_is_refused() {
        let inner = record(0x0F, &0u32.to_le_bytes());
        let chunk = |size: u64, crc: u32| {
            let mut body = Vec::new();
            body.extend_from_slice(&0u64.to_le_bytes());
            body.extend_from_slice(&0u64.to_le_bytes());
            body.extend_from_slice(&size.to_le_bytes());
            body.extend_from_slice(&crc.to_le_bytes());
            body.extend_from_slice(&string(""));
            body.extend_from_slice(&(inner.len() as u64).to_le_bytes());
            body.extend_from_slice(&inner);
            record(0x06, &body)
        };
        let good = crc32fast::hash(&inner);
        assert_eq!(
            check(&file(&[chunk(inner.len() as u64, good)])).problem,
            None
        );
        assert!(
            check(&file(&[chunk(inner.len() as u64, good ^ 1)]))
                .problem
                .is_some()
        );
        assert!(check(&file(&[chunk(1 << 62, good)])).problem.is_some());
        assert!(
            check(&file(&[chunk(inner.len() as u64 + 1, good)]))
                .problem
                .is_some()
        );
    }

    #[test]
    fn random_bytes_never_panic() {
        let mut x = 0x1234_5678_9abc_def0u64;
        for n in 0..2000 {
            let mut f = MAGIC.to_vec();
            for _ in 0..(n % 97) {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                f.push(x as u8);
            }
            let c = check(&f);
            assert!(c.sound <= f.len());
        }
    }
}
