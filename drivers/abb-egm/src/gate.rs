//! Who may feed the stream (pure). EGM has no authentication, so the receiver guards what
//! it can: after the first accepted datagram it pins the controller's source port (a new
//! port is taken only after the pinned one has been silent for [`REPIN_AFTER_NS`], as
//! after a controller restart), and a sequence number far ahead of the stream is held
//! until the next datagram confirms it, so that one forged datagram cannot make the
//! receiver drop the real stream as stale.

use std::net::SocketAddr;

/// A pinned source silent for this long may be replaced by a new one, ns.
pub const REPIN_AFTER_NS: u64 = 1_000_000_000;

/// A forward jump of more than this many sequence numbers needs confirmation.
pub const CONFIRM_JUMP: u32 = 50;

/// What to do with one datagram.
#[derive(Debug, Clone, PartialEq)]
pub enum Admit<T> {
    /// Pass this on.
    Pass(T),
    /// Pass the held datagram, now confirmed, and then this one.
    Confirmed(T, T),
    /// From another port than the pinned one while it is live: refused.
    WrongPort,
    /// Held until the next datagram says whether it belongs to the stream.
    Held,
}

/// The gate's state.
#[derive(Debug, Clone)]
pub struct Gate<T> {
    source: Option<SocketAddr>,
    last_ns: u64,
    /// The newest sequence number passed.
    last_seq: Option<u32>,
    held: Option<(u32, T)>,
    /// Held datagrams that the stream did not confirm (dropped).
    pub unconfirmed: u64,
}

impl<T> Default for Gate<T> {
    fn default() -> Self {
        Gate {
            source: None,
            last_ns: 0,
            last_seq: None,
            held: None,
            unconfirmed: 0,
        }
    }
}

/// How far `seq` is ahead of `last` (wrapping), if it is ahead at all.
fn ahead(last: u32, seq: u32) -> Option<u32> {
    let d = seq.wrapping_sub(last);
    (d != 0 && d < u32::MAX / 2).then_some(d)
}

impl<T> Gate<T> {
    /// One datagram from `from` with sequence number `seq`, received at `now_ns`
    /// (monotonic). `item` is what passes on.
    pub fn admit(&mut self, from: SocketAddr, seq: u32, now_ns: u64, item: T) -> Admit<T> {
        match self.source {
            Some(s) if s != from && now_ns.saturating_sub(self.last_ns) < REPIN_AFTER_NS => {
                return Admit::WrongPort;
            }
            Some(s) if s != from => {
                // The pinned source went quiet: a restarted controller, a new session.
                self.last_seq = None;
                self.held = None;
            }
            _ => {}
        }
        self.source = Some(from);
        self.last_ns = now_ns;
        if let Some((held_seq, held)) = self.held.take() {
            if ahead(held_seq, seq).is_some_and(|d| d <= CONFIRM_JUMP) {
                self.last_seq = Some(seq);
                return Admit::Confirmed(held, item);
            }
            self.unconfirmed += 1;
        }
        let jump = self.last_seq.and_then(|l| ahead(l, seq));
        if jump.is_some_and(|d| d > CONFIRM_JUMP) {
            self.held = Some((seq, item));
            return Admit::Held;
        }
        if jump.is_some() || self.last_seq.is_none() {
            self.last_seq = Some(seq);
        }
        Admit::Pass(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([192, 168, 125, 1], port))
    }

    #[test]
    fn a_forged_jump_is_held_and_dropped_when_the_stream_goes_on() {
        let mut g = Gate::default();
        for s in 1..=10u32 {
            assert_eq!(
                g.admit(addr(6511), s, u64::from(s) * 4 * MS, s),
                Admit::Pass(s)
            );
        }
        // A forged datagram 900 ahead, from the controller's address and port.
        assert_eq!(g.admit(addr(6511), 910, 41 * MS, 910), Admit::Held);
        // The real stream continues: the forgery is dropped, the stream passes.
        assert_eq!(g.admit(addr(6511), 11, 44 * MS, 11), Admit::Pass(11));
        assert_eq!(g.admit(addr(6511), 12, 48 * MS, 12), Admit::Pass(12));
        assert_eq!(g.unconfirmed, 1);
    }

    #[test]
    fn a_real_jump_is_confirmed_by_the_next_datagram() {
        let mut g = Gate::default();
        g.admit(addr(6511), 1, 0, 1);
        assert_eq!(g.admit(addr(6511), 500, 4 * MS, 500), Admit::Held);
        assert_eq!(
            g.admit(addr(6511), 501, 8 * MS, 501),
            Admit::Confirmed(500, 501)
        );
        assert_eq!(g.admit(addr(6511), 502, 12 * MS, 502), Admit::Pass(502));
        assert_eq!(g.unconfirmed, 0);
    }

    #[test]
    fn another_port_is_refused_while_the_pinned_one_is_live_and_taken_after_silence() {
        let mut g = Gate::default();
        g.admit(addr(6511), 1, 0, 1);
        assert_eq!(g.admit(addr(40000), 2, 4 * MS, 2), Admit::WrongPort);
        assert_eq!(g.admit(addr(6511), 2, 8 * MS, 2), Admit::Pass(2));
        // The controller restarts and streams from a new port, from sequence 0.
        let later = 8 * MS + REPIN_AFTER_NS + MS;
        assert_eq!(g.admit(addr(40001), 0, later, 0), Admit::Pass(0));
        assert_eq!(g.admit(addr(40001), 1, later + 4 * MS, 1), Admit::Pass(1));
    }

    #[test]
    fn small_gaps_and_repeats_pass_to_the_sequence_tracker() {
        let mut g = Gate::default();
        g.admit(addr(6511), 1, 0, 1);
        assert_eq!(g.admit(addr(6511), 5, MS, 5), Admit::Pass(5));
        assert_eq!(g.admit(addr(6511), 5, 2 * MS, 5), Admit::Pass(5));
        assert_eq!(g.admit(addr(6511), 3, 3 * MS, 3), Admit::Pass(3));
    }
}
