//! What an input measures of the arm. Each kind is a constant of [`Facts`] in its own file
//! ([`cable`], [`tracker`]): what one reading is ([`ReadingKind`]), where its frame is
//! ([`Placement`]), how its anchors and zeros are ([`AnchorPer`], [`Zero`]), and its
//! words. Everything else the core asks of a kind (its rows, a point's error, what a new
//! recording refits) is derived from those facts, so a new kind is its file, one variant
//! here and one arm of [`Measurement::facts`].

mod ball_bar;
mod cable;
mod tracker;

use cablecal_model::point;
pub use cablecal_model::point::ReadingKind;

/// What an input measures of the arm: the contract names of `--measurement`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Measurement {
    /// A drawstring's length from a fixed anchor to a point on the flange.
    #[default]
    Cable,
    /// The 3-D position of a target on the flange, in a tracker's frame.
    Point,
    /// Position and orientation of that target.
    Pose,
    /// A ball-bar's length between a ball fixed per setup and a ball on the flange.
    BallBar,
}

/// Where a kind's readings are referred to, and so what a new recording brings that the
/// calibration has to fit again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// To a point fixed in the robot's base frame (an anchor), with a zero per session: a
    /// new recording refits its anchors and those of its zeros that are not known.
    Anchor,
    /// To an instrument's own frame, placed anew for every session: a new recording
    /// refits the base-to-instrument transform of its sessions.
    Setup,
}

/// How many anchors a kind of [`Placement::Anchor`] has (a [`Placement::Setup`] kind has
/// none; its facts say [`AnchorPer::Recording`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnchorPer {
    /// One per recording: the sensor stays where it is for all sessions of a file (it may
    /// be moved between two), and the robot file may give it.
    Recording,
    /// One per session: every setup places its fixed point anew, and only the data can
    /// say where.
    Session,
}

/// Whether a session's zero (the length a reading adds to the distance) is fitted or known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Zero {
    /// Fitted per session (a drawstring's zero is wherever the indicator was tared).
    Fitted,
    /// Known: the reading is the whole distance (held at zero offset, so the distances'
    /// scale is the instrument's and the fit can see the arm's).
    Known,
}

/// The facts of one measurement kind: all the core reads of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Facts {
    /// The contract name of `--measurement` and of the JSON's `measurement`.
    pub name: &'static str,
    pub reading: ReadingKind,
    pub placement: Placement,
    pub anchors: AnchorPer,
    pub zero: Zero,
    /// Whether an input is read through a `--mapping` file naming its columns.
    pub mapped: bool,
    /// What one reading is, in words (why a parameter it cannot see is held).
    pub description: &'static str,
}

impl Measurement {
    /// Every kind, in the order `--help` lists them.
    pub const ALL: [Measurement; 4] = [
        Measurement::Cable,
        Measurement::Point,
        Measurement::Pose,
        Measurement::BallBar,
    ];

    /// The kind's facts: the one place each kind is mapped to what it is.
    pub fn facts(self) -> &'static Facts {
        match self {
            Measurement::Cable => &cable::CABLE,
            Measurement::Point => &tracker::POINT,
            Measurement::Pose => &tracker::POSE,
            Measurement::BallBar => &ball_bar::BALL_BAR,
        }
    }

    /// The kind an input implies: the mapped kind of the reading a `--mapping` file gives,
    /// or without one the kind read without a mapping (the cable).
    pub fn implied(mapped: Option<ReadingKind>) -> Option<Measurement> {
        let wanted = mapped.unwrap_or(ReadingKind::Length);
        Measurement::ALL
            .into_iter()
            .find(|m| m.mapped() == mapped.is_some() && m.reading() == wanted)
    }

    pub fn parse(s: &str) -> Option<Measurement> {
        Measurement::ALL.into_iter().find(|m| m.name() == s)
    }

    pub fn name(self) -> &'static str {
        self.facts().name
    }

    /// What one reading is.
    pub fn reading(self) -> ReadingKind {
        self.facts().reading
    }

    /// Where the readings are referred to.
    pub fn placement(self) -> Placement {
        self.facts().placement
    }

    /// How many anchors the kind has.
    pub fn anchors(self) -> AnchorPer {
        self.facts().anchors
    }

    /// Whether a session's zero is fitted.
    pub fn zero(self) -> Zero {
        self.facts().zero
    }

    /// Whether an input names its columns in a `--mapping` file.
    pub fn mapped(self) -> bool {
        self.facts().mapped
    }

    /// What one reading is, in words (why a parameter it cannot see is held).
    pub fn description(self) -> &'static str {
        self.facts().description
    }

    /// Residual rows per measured point: a length, a position, or a position and a turn.
    pub fn rows(self) -> usize {
        match self.reading() {
            ReadingKind::Length => 1,
            ReadingKind::Position => 3,
            ReadingKind::PositionAndTurn => 6,
        }
    }

    /// The first rows of a point that make its error (the others, a pose's turn, weigh
    /// in the fit but are not scored as position).
    pub fn error_rows(self) -> usize {
        match self.reading() {
            ReadingKind::Length => 1,
            ReadingKind::Position | ReadingKind::PositionAndTurn => 3,
        }
    }

    /// The square of one point's error (mm²) from its unweighted rows.
    pub fn point_square(self, rows: &[f64]) -> f64 {
        match self.reading() {
            ReadingKind::Length => rows[0] * rows[0],
            ReadingKind::Position | ReadingKind::PositionAndTurn => position_square(rows),
        }
    }

    /// One point's error (mm) from its unweighted rows: a length's residual itself
    /// (signed), or the distance between the measured and the modelled position.
    pub fn point_error(self, rows: &[f64]) -> f64 {
        match self.reading() {
            ReadingKind::Length => rows[0],
            ReadingKind::Position | ReadingKind::PositionAndTurn => position_square(rows).sqrt(),
        }
    }

    /// What a point's error is, in words.
    pub fn error_name(self) -> &'static str {
        match self.reading() {
            ReadingKind::Length => "cable-length error",
            ReadingKind::Position | ReadingKind::PositionAndTurn => "position error",
        }
    }

    /// Whether a reading is a target's position (a point without one is refused).
    pub fn reads_position(self) -> bool {
        match self.reading() {
            ReadingKind::Length => false,
            ReadingKind::Position | ReadingKind::PositionAndTurn => true,
        }
    }

    /// Whether a point's reading is one this kind measures (a turn, when the kind reads one,
    /// is checked apart: [`Measurement::reads_turn`]).
    pub fn accepts(self, reading: &point::Reading) -> bool {
        match (self.reading(), reading) {
            (ReadingKind::Length, point::Reading::Length(_)) => true,
            (ReadingKind::Position | ReadingKind::PositionAndTurn, point::Reading::Target(_)) => {
                true
            }
            (ReadingKind::Length, point::Reading::Target(_)) => false,
            (ReadingKind::Position | ReadingKind::PositionAndTurn, point::Reading::Length(_)) => {
                false
            }
        }
    }

    /// Whether a reading carries the target's orientation too.
    pub fn reads_turn(self) -> bool {
        match self.reading() {
            ReadingKind::Length | ReadingKind::Position => false,
            ReadingKind::PositionAndTurn => true,
        }
    }

    /// Whether a point's rows are enough to carry the harmonic joint errors (two per joint)
    /// in the automatic model selection: several rows per point are, a single length is
    /// left the smaller set.
    pub fn offers_harmonics(self) -> bool {
        self.rows() > 1
    }
}

/// The squared 3-D position error (mm²) of one point's first three unweighted rows.
pub fn position_square(rows: &[f64]) -> f64 {
    rows[0] * rows[0] + rows[1] * rows[1] + rows[2] * rows[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_rows_follow_the_reading() {
        for m in Measurement::ALL {
            assert_eq!(Measurement::parse(m.name()), Some(m));
            assert!(m.error_rows() <= m.rows());
        }
        assert_eq!(Measurement::parse("laser"), None);
        assert_eq!(
            [Measurement::Cable, Measurement::Point, Measurement::Pose].map(Measurement::rows),
            [1, 3, 6],
            "a length, a position, a position and a turn"
        );
    }

    #[test]
    fn a_point_error_is_the_signed_length_or_the_distance() {
        assert_eq!(Measurement::Cable.point_error(&[-0.5]), -0.5);
        assert_eq!(Measurement::Cable.point_square(&[-0.5]), 0.25);
        let rows = [3.0, 0.0, 4.0, 0.1, 0.1, 0.1];
        assert_eq!(Measurement::Point.point_error(&rows[..3]), 5.0);
        assert_eq!(
            Measurement::Pose.point_error(&rows),
            5.0,
            "the turn is not scored"
        );
        assert_eq!(Measurement::Pose.point_square(&rows), 25.0);
    }

    #[test]
    fn a_kind_accepts_its_own_readings_only() {
        let length = point::Reading::Length(500.0);
        let target = point::Reading::Target(point::Target {
            position: [1.0, 2.0, 3.0],
            rotation: None,
            sigma_mm: None,
            sigma_deg: None,
        });
        assert!(Measurement::Cable.accepts(&length) && !Measurement::Cable.accepts(&target));
        for m in [Measurement::Point, Measurement::Pose] {
            assert!(m.accepts(&target) && !m.accepts(&length));
        }
    }

    #[test]
    fn only_the_instrument_frame_kinds_have_setups_and_mappings() {
        assert_eq!(Measurement::Cable.placement(), Placement::Anchor);
        assert!(!Measurement::Cable.reads_position() && !Measurement::Cable.offers_harmonics());
        for m in [Measurement::Point, Measurement::Pose] {
            assert_eq!(m.placement(), Placement::Setup);
            assert!(m.reads_position() && m.offers_harmonics());
            assert_eq!(m.reads_turn(), m == Measurement::Pose);
        }
    }
}
