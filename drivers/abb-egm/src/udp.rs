//! The EGM receiver: a UDP socket the controller streams to. Only datagrams from the
//! configured controller address are accepted; every datagram is stamped on receipt and
//! everything refused is counted by reason.

use crate::codec::{DecodeError, MAX_DATAGRAM, RobotSample, decode_robot};
use crate::gate::{Admit, Gate};
use crate::seq::{SeqEvent, SeqStats, SeqTracker};
use hostclock::Stamp;
use std::net::{IpAddr, SocketAddr};
use tokio::net::UdpSocket;

/// One accepted feedback message.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    pub sample: RobotSample,
    /// Host time when the datagram was read.
    pub received: Stamp,
    pub event: SeqEvent,
    pub from: SocketAddr,
}

/// Counts of the receiver.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecvStats {
    pub seq: SeqStats,
    /// Datagrams from an address other than the controller's.
    pub wrong_source: u64,
    pub malformed: u64,
    pub oversized: u64,
    /// Repeated or out-of-order sequence numbers (dropped).
    pub stale: u64,
    /// Datagrams far ahead of the stream that the next datagram did not confirm (dropped;
    /// see [`crate::gate`]).
    pub unconfirmed: u64,
}

/// Why a datagram was not accepted.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Accept(RobotSample),
    WrongSource,
    Refused(DecodeError),
}

/// An address in its canonical form: an IPv4-mapped IPv6 address (what a socket bound
/// to `[::]` reports for an IPv4 peer) as the IPv4 address it maps.
pub fn canonical(ip: IpAddr) -> IpAddr {
    match ip {
        IpAddr::V6(v6) => v6.to_ipv4_mapped().map_or(IpAddr::V6(v6), IpAddr::V4),
        v4 => v4,
    }
}

/// Pure classification of one datagram from `from`, given the expected controller.
pub fn classify(bytes: &[u8], from: SocketAddr, controller: IpAddr) -> Verdict {
    if canonical(from.ip()) != canonical(controller) {
        return Verdict::WrongSource;
    }
    match decode_robot(bytes) {
        Ok(s) => Verdict::Accept(s),
        Err(e) => Verdict::Refused(e),
    }
}

/// Listens for the controller's EGM stream.
#[derive(Debug)]
pub struct EgmReceiver {
    socket: UdpSocket,
    controller: IpAddr,
    tracker: SeqTracker,
    stats: RecvStats,
    buf: Vec<u8>,
    gate: Gate<Received>,
    ready: std::collections::VecDeque<Received>,
}

impl EgmReceiver {
    /// Binds `bind` (HOST:PORT) and accepts datagrams from `controller` only.
    pub async fn bind(bind: SocketAddr, controller: IpAddr) -> std::io::Result<EgmReceiver> {
        Ok(EgmReceiver {
            socket: UdpSocket::bind(bind).await?,
            controller,
            tracker: SeqTracker::default(),
            stats: RecvStats::default(),
            // Larger than any datagram we accept, so an oversized one is seen as such.
            buf: vec![0u8; MAX_DATAGRAM + 1024],
            gate: Gate::default(),
            ready: std::collections::VecDeque::new(),
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    pub fn stats(&self) -> RecvStats {
        let mut s = self.stats;
        s.seq = self.tracker.stats;
        s.unconfirmed = self.gate.unconfirmed;
        s
    }

    /// The next accepted message; refused datagrams are counted and skipped.
    pub async fn recv(&mut self) -> std::io::Result<Received> {
        loop {
            if let Some(mut r) = self.ready.pop_front() {
                r.event = self.tracker.observe(r.sample.seqno);
                if r.event == SeqEvent::Stale {
                    self.stats.stale += 1;
                    continue;
                }
                return Ok(r);
            }
            let (n, from) = self.socket.recv_from(&mut self.buf).await?;
            let received = Stamp::now();
            match classify(&self.buf[..n], from, self.controller) {
                Verdict::WrongSource => self.stats.wrong_source += 1,
                Verdict::Refused(DecodeError::Oversized(_)) => self.stats.oversized += 1,
                Verdict::Refused(_) => self.stats.malformed += 1,
                Verdict::Accept(sample) => {
                    let seq = sample.seqno;
                    let r = Received {
                        sample,
                        received,
                        event: SeqEvent::First,
                        from,
                    };
                    match self.gate.admit(from, seq, received.mono_ns, r) {
                        Admit::Pass(r) => self.ready.push_back(r),
                        Admit::Confirmed(held, r) => self.ready.extend([held, r]),
                        Admit::WrongPort => self.stats.wrong_source += 1,
                        Admit::Held => {}
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ipv4_controller_is_recognised_through_a_dual_stack_socket() {
        let controller: IpAddr = "192.168.125.1".parse().unwrap();
        let mapped: SocketAddr = "[::ffff:192.168.125.1]:6511".parse().unwrap();
        let plain: SocketAddr = "192.168.125.1:6511".parse().unwrap();
        let other: SocketAddr = "[::ffff:192.168.125.2]:6511".parse().unwrap();
        // Not a valid message, so refused as malformed: but not as from the wrong source.
        assert!(matches!(
            classify(b"x", mapped, controller),
            Verdict::Refused(_)
        ));
        assert!(matches!(
            classify(b"x", plain, controller),
            Verdict::Refused(_)
        ));
        assert!(matches!(
            classify(b"x", other, controller),
            Verdict::WrongSource
        ));
        let v6: IpAddr = "::ffff:192.168.125.1".parse().unwrap();
        assert!(matches!(classify(b"x", plain, v6), Verdict::Refused(_)));
    }
}
