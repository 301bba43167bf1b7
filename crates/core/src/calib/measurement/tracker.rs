//! A laser tracker (or any instrument with a frame of its own): the position of a target
//! on the flange, and for a pose also its orientation, in the tracker's frame, placed anew
//! for every session. Its exports name their columns in a `--mapping` file.

use super::{AnchorPer, Facts, Placement, ReadingKind, Zero};

pub(super) const POINT: Facts = Facts {
    name: "point",
    reading: ReadingKind::Position,
    placement: Placement::Setup,
    anchors: AnchorPer::Recording,
    zero: Zero::Fitted,
    mapped: true,
    description: "a tracked point (in a tracker frame of its own)",
};

pub(super) const POSE: Facts = Facts {
    name: "pose",
    reading: ReadingKind::PositionAndTurn,
    description: "a tracked pose (in a tracker frame of its own)",
    ..POINT
};
