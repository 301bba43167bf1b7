//! Sequence-number tracking: what the stream lost, repeated or restarted.

/// Counts of what the sequence numbers say about the stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqStats {
    pub received: u64,
    /// Messages missing between consecutive sequence numbers.
    pub lost: u64,
    /// Gaps (runs of missing messages).
    pub gaps: u64,
    /// Repeated or older sequence numbers (dropped).
    pub stale: u64,
    /// Restarts: a sequence number of 0, or a jump far back (a new EGM session).
    pub resets: u64,
}

/// What one sequence number means relative to the previous one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqEvent {
    First,
    InOrder,
    Gap(u32),
    Stale,
    Reset,
}

/// Follows the controller's sequence numbers (u32, wrapping).
#[derive(Debug, Clone, Default)]
pub struct SeqTracker {
    last: Option<u32>,
    pub stats: SeqStats,
}

/// A backwards step larger than this is a new session rather than a late datagram.
const RESET_WINDOW: u32 = 1000;

impl SeqTracker {
    pub fn observe(&mut self, seq: u32) -> SeqEvent {
        let event = match self.last {
            None => SeqEvent::First,
            Some(_) if seq == 0 => SeqEvent::Reset,
            Some(last) => {
                let ahead = seq.wrapping_sub(last);
                if ahead == 1 {
                    SeqEvent::InOrder
                } else if ahead == 0 {
                    SeqEvent::Stale
                } else if ahead < u32::MAX / 2 {
                    SeqEvent::Gap(ahead - 1)
                } else if last.wrapping_sub(seq) <= RESET_WINDOW {
                    SeqEvent::Stale
                } else {
                    SeqEvent::Reset
                }
            }
        };
        match event {
            SeqEvent::Stale => self.stats.stale += 1,
            SeqEvent::Gap(n) => {
                self.stats.gaps += 1;
                self.stats.lost += u64::from(n);
            }
            SeqEvent::Reset => self.stats.resets += 1,
            SeqEvent::First | SeqEvent::InOrder => {}
        }
        if event != SeqEvent::Stale {
            self.last = Some(seq);
            self.stats.received += 1;
        }
        event
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_repeats_wraps_and_resets() {
        let mut t = SeqTracker::default();
        assert_eq!(t.observe(5), SeqEvent::First);
        assert_eq!(t.observe(6), SeqEvent::InOrder);
        assert_eq!(t.observe(9), SeqEvent::Gap(2));
        assert_eq!(t.observe(8), SeqEvent::Stale);
        assert_eq!(t.observe(0), SeqEvent::Reset);
        assert_eq!(t.observe(1), SeqEvent::InOrder);
        let mut w = SeqTracker::default();
        w.observe(u32::MAX);
        assert_eq!(w.observe(0), SeqEvent::Reset);
        let mut w = SeqTracker::default();
        w.observe(u32::MAX - 1);
        assert_eq!(w.observe(u32::MAX), SeqEvent::InOrder);
        assert_eq!(
            t.stats,
            SeqStats {
                received: 5,
                lost: 2,
                gaps: 1,
                stale: 1,
                resets: 1
            }
        );
    }
}
