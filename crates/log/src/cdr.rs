//! XCDR1 little-endian payloads as ROS 2 writes them (encapsulation `00 01 00 00`, each
//! primitive aligned to its size from the start of the payload after that header): the
//! writer every ROS 2 message of the bags is made with.

pub(crate) const ENCAPSULATION: [u8; 4] = [0, 1, 0, 0];

/// A CDR payload being written.
pub(crate) struct CdrWriter(pub(crate) Vec<u8>);

impl CdrWriter {
    pub(crate) fn new() -> Self {
        CdrWriter(ENCAPSULATION.to_vec())
    }
    /// A `builtin_interfaces/Time` of `ns` nanoseconds.
    pub(crate) fn stamp(&mut self, ns: u64) {
        self.i32((ns / 1_000_000_000) as i32);
        self.u32((ns % 1_000_000_000) as u32);
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    pub(crate) fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }
}
