//! What each entry of the parameter vector is to the stages that treat parameters by
//! kind: its unit, the box the searches keep it in, its role in the prior, its priority
//! when two redundant parameters compete, and whether it is a fact of the cell. The block
//! that adds an entry to the layout gives it its spec; every stage reads the spec and
//! none keeps a table of its own.

/// The internal unit of an entry, and the display, solver and SI units it maps to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Millimetres: shown in mm, solved in mm, 1000 per metre.
    Mm,
    /// Radians: shown in degrees, solved in mrad.
    Rad,
    /// A plain ratio (the cable gain error): shown in ppm, solved in units of 100 ppm.
    Ratio,
    /// Radians per metre of lever arm (a compliance): shown in mdeg/m, solved in mrad/m.
    RadPerM,
}

impl Unit {
    /// Display units per internal unit.
    pub fn display_scale(self) -> f64 {
        match self {
            Unit::Mm => 1.0,
            Unit::Rad => 1f64.to_degrees(),
            Unit::Ratio => 1e6,
            Unit::RadPerM => 1e3 * 1f64.to_degrees(),
        }
    }

    /// The display unit's name (a contract of the JSON report).
    pub fn name(self) -> &'static str {
        match self {
            Unit::Mm => "mm",
            Unit::Rad => "deg",
            Unit::Ratio => "ppm",
            Unit::RadPerM => "mdeg_per_m",
        }
    }

    /// Internal units per solver unit: 1 mm, 1 mrad, 100 ppm, 1 mrad/m, so the columns
    /// of the scaled Jacobian have comparable size.
    pub fn solver_scale(self) -> f64 {
        match self {
            Unit::Mm => 1.0,
            Unit::Rad | Unit::RadPerM => 1e-3,
            Unit::Ratio => 1e-4,
        }
    }

    /// Internal units per SI unit.
    pub fn si_scale(self) -> f64 {
        match self {
            Unit::Mm => 1000.0,
            Unit::Rad | Unit::Ratio | Unit::RadPerM => 1.0,
        }
    }
}

/// Where a search box is centred.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Centre {
    /// On the nominal value (the robot file's).
    Nominal,
    /// On the start of the search (a value guessed from the data).
    Start,
}

/// The box the derivative-free searches keep an entry in: `centre ± half_width`
/// (internal units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    pub centre: Centre,
    pub half_width: f64,
}

/// How the Gaussian prior treats an entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PriorRole {
    /// No prior: a fact of the cell whose nominal is a guess.
    Free,
    /// The arm's geometry: pulled toward nominal by the prior's length or angle spread,
    /// which the filters start from too.
    Geometry,
    /// A joint error of the first order: pulled toward zero by the prior's spread.
    JointError,
    /// A joint harmonic of order two or more: pulled harder toward zero.
    HigherHarmonic,
}

/// The spec of one entry of the parameter vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spec {
    pub unit: Unit,
    pub bound: Bound,
    pub prior: PriorRole,
    /// Lower stays free first when two redundant parameters compete.
    pub priority: u8,
    /// Fitted by the "before" of the base model: how the cell is set up (the cable's
    /// anchor and offsets, a tracker's setups and target), not how the arm is built.
    pub before: bool,
    /// A fact of the cell's sensor rather than of the arm (reports mark its change).
    pub cell: bool,
}

fn bound(centre: Centre, half_width: f64) -> Bound {
    Bound { centre, half_width }
}

fn length_or_angle(is_angle: bool) -> Unit {
    if is_angle { Unit::Rad } else { Unit::Mm }
}

impl Spec {
    /// A DH (or Hayati) link parameter.
    pub fn link(is_angle: bool) -> Spec {
        let half = if is_angle { 2f64.to_radians() } else { 10.0 };
        Spec {
            unit: length_or_angle(is_angle),
            bound: bound(Centre::Nominal, half),
            prior: PriorRole::Geometry,
            priority: 2,
            before: false,
            cell: false,
        }
    }

    /// A coordinate of a cable anchor.
    pub fn anchor() -> Spec {
        Spec {
            unit: Unit::Mm,
            bound: bound(Centre::Start, 200.0),
            prior: PriorRole::Free,
            priority: 0,
            before: true,
            cell: true,
        }
    }

    /// A coordinate of the cable's attachment point on the flange.
    pub fn tool() -> Spec {
        Spec {
            unit: Unit::Mm,
            bound: bound(Centre::Nominal, 50.0),
            prior: PriorRole::Geometry,
            priority: 3,
            before: false,
            cell: false,
        }
    }

    /// A session's cable offset.
    pub fn offset() -> Spec {
        Spec {
            priority: 1,
            ..Spec::anchor()
        }
    }

    /// The cable's gain error.
    pub fn gain() -> Spec {
        Spec {
            unit: Unit::Ratio,
            bound: bound(Centre::Nominal, 0.01),
            prior: PriorRole::Free,
            priority: 4,
            before: false,
            cell: true,
        }
    }

    /// A joint's gravity compliance.
    pub fn compliance() -> Spec {
        Spec {
            unit: Unit::RadPerM,
            bound: bound(Centre::Nominal, 2f64.to_radians()),
            prior: PriorRole::JointError,
            priority: 5,
            before: false,
            cell: false,
        }
    }

    /// A joint harmonic of `order` (1-based).
    pub fn harmonic(order: usize) -> Spec {
        Spec {
            unit: Unit::Rad,
            bound: bound(Centre::Nominal, 2f64.to_radians()),
            prior: if order >= 2 {
                PriorRole::HigherHarmonic
            } else {
                PriorRole::JointError
            },
            priority: 6,
            before: false,
            cell: false,
        }
    }

    /// A coordinate of a tracker's target on the flange, or (`is_angle`) of its turn.
    pub fn target(is_angle: bool) -> Spec {
        let half = if is_angle { 5f64.to_radians() } else { 50.0 };
        Spec {
            unit: length_or_angle(is_angle),
            bound: bound(Centre::Nominal, half),
            prior: PriorRole::Free,
            priority: 1,
            before: true,
            cell: false,
        }
    }

    /// An entry of a tracker setup's base-to-tracker transform.
    pub fn setup(is_angle: bool) -> Spec {
        let half = if is_angle { 2f64.to_radians() } else { 50.0 };
        Spec {
            unit: length_or_angle(is_angle),
            bound: bound(Centre::Start, half),
            prior: PriorRole::Free,
            priority: 0,
            before: true,
            cell: true,
        }
    }
}

#[cfg(test)]
mod tests {
    //! The policy the specs carry, stated as rules over every entry of every kind of
    //! layout. (The seven tables the stages kept before the specs were checked against
    //! these reads entry for entry until they matched, then deleted.)
    use super::*;
    use crate::calib::params::{Group, Layout, Measurement, ModelKind, Placement};
    use cablecal_model::kinematics::links_of;
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};

    fn every_layout() -> Vec<Layout> {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        let nominal = links_of(&robot);
        let mut all = Vec::new();
        for measurement in Measurement::ALL {
            for model in [ModelKind::Dh, ModelKind::Hayati] {
                for order in [1, 3] {
                    all.push(Layout::for_recordings(
                        model,
                        &nominal,
                        3,
                        measurement,
                        order,
                        &[0, 1, 1],
                    ));
                }
            }
        }
        all
    }

    #[test]
    fn angles_are_radians_and_boxes_are_positive() {
        for layout in every_layout() {
            for (j, p) in layout.params().iter().enumerate() {
                let s = &p.spec;
                assert_eq!(p.is_angle, s.unit == Unit::Rad, "{}", p.name);
                assert_eq!(layout.unit(j), s.unit.name());
                assert!(s.bound.half_width > 0.0, "{}", p.name);
                // A box centred on the start is one around a guess from the data.
                let guessed = matches!(p.group, Group::P0 | Group::Offsets | Group::Setup);
                assert_eq!(s.bound.centre == Centre::Start, guessed, "{}", p.name);
            }
        }
    }

    #[test]
    fn facts_of_the_cell_have_no_prior_and_come_first() {
        for layout in every_layout() {
            let tracker = layout.measurement().placement() == Placement::Setup;
            for p in layout.params() {
                let s = &p.spec;
                if s.cell || (tracker && p.group == Group::Tool) {
                    assert_eq!(s.prior, PriorRole::Free, "{}", p.name);
                }
                if s.before {
                    assert!(s.priority <= 1, "{}: the setup stays free first", p.name);
                }
                let arm = matches!(p.group, Group::Dh | Group::Compliance | Group::Harmonic(_));
                assert!(!(arm && (s.cell || s.before)), "{}", p.name);
                let higher = matches!(p.group, Group::Harmonic(h) if h >= 2);
                assert_eq!(s.prior == PriorRole::HigherHarmonic, higher, "{}", p.name);
            }
        }
    }

    #[test]
    fn the_arm_outranks_the_joint_errors_and_the_gain() {
        for layout in every_layout() {
            let priority = |g: Group| {
                layout
                    .params()
                    .iter()
                    .filter(|p| p.group == g)
                    .map(|p| p.spec.priority)
                    .max()
            };
            let dh = priority(Group::Dh).unwrap();
            for g in [Group::Compliance, Group::Harmonic(1)] {
                assert!(priority(g).unwrap() > dh, "{g:?}");
            }
            if layout.measurement().placement() == Placement::Anchor {
                assert!(priority(Group::Gain).unwrap() > dh);
            }
        }
    }
}
