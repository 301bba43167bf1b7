//! The drawstring: a cable's length from an anchor fixed in the cell to a point on the
//! flange, read through an indicator tared per session.

use super::{AnchorPer, Facts, Placement, ReadingKind, Zero};

pub(super) const CABLE: Facts = Facts {
    name: "cable",
    reading: ReadingKind::Length,
    placement: Placement::Anchor,
    anchors: AnchorPer::Recording,
    zero: Zero::Fitted,
    mapped: false,
    description: "a single cable length",
};
