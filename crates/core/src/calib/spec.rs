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
    //! The policy tables the stages kept before the specs, as oracles: every spec read
    //! must give what its table gave, entry for entry, on every kind of layout.
    use super::*;
    use crate::calib::params::{Group, Layout, Measurement, ModelKind};
    use cablecal_model::kinematics::links_of;
    use cablecal_model::robot::{IRB120_NOMINAL, RobotFile};

    /// (display scale, unit, solver scale, SI scale) as `Layout` computed them.
    fn units_table(g: Group, is_angle: bool) -> (f64, &'static str, f64, f64) {
        let (display, unit) = if is_angle {
            (1f64.to_degrees(), "deg")
        } else {
            match g {
                Group::Gain => (1e6, "ppm"),
                Group::Compliance => (1e3 * 1f64.to_degrees(), "mdeg_per_m"),
                _ => (1.0, "mm"),
            }
        };
        let solver = match g {
            _ if is_angle => 1e-3,
            Group::Gain => 1e-4,
            Group::Compliance => 1e-3,
            _ => 1.0,
        };
        let si = if is_angle || matches!(g, Group::Gain | Group::Compliance) {
            1.0
        } else {
            1000.0
        };
        (display, unit, solver, si)
    }

    /// The search box of `run::bounds`: (centred on the start, half width).
    fn bounds_table(g: Group, is_angle: bool) -> (bool, f64) {
        match g {
            Group::Dh if is_angle => (false, 2f64.to_radians()),
            Group::Dh => (false, 10.0),
            Group::Tool if is_angle => (false, 5f64.to_radians()),
            Group::Tool => (false, 50.0),
            Group::Setup if is_angle => (true, 2f64.to_radians()),
            Group::Setup => (true, 50.0),
            Group::P0 | Group::Offsets => (true, 200.0),
            Group::Gain => (false, 0.01),
            Group::Compliance | Group::Harmonic(_) => (false, 2f64.to_radians()),
        }
    }

    /// The prior's weight class (0 free, 1 higher harmonic, 2 angle, 3 length) and
    /// whether the filters start from the prior's spread.
    fn prior_table(g: Group, is_angle: bool, tracker: bool) -> (u8, bool) {
        let weight = match g {
            Group::P0 | Group::Offsets | Group::Gain | Group::Setup => 0,
            Group::Tool if tracker => 0,
            Group::Harmonic(h) if h >= 2 => 1,
            _ if is_angle => 2,
            _ => 3,
        };
        let spread = match g {
            Group::Tool if tracker => false,
            Group::Dh | Group::Tool => true,
            _ => false,
        };
        (weight, spread)
    }

    /// (priority, fitted by "before", a fact of the cell).
    fn roles_table(g: Group, tracker: bool) -> (u8, bool, bool) {
        let priority = match g {
            Group::Tool if tracker => 1,
            Group::P0 | Group::Setup => 0,
            Group::Offsets => 1,
            Group::Dh => 2,
            Group::Tool => 3,
            Group::Gain => 4,
            Group::Compliance => 5,
            Group::Harmonic(_) => 6,
        };
        let before = match g {
            Group::P0 | Group::Offsets | Group::Setup => true,
            Group::Tool => tracker,
            _ => false,
        };
        let cell = matches!(g, Group::P0 | Group::Offsets | Group::Gain | Group::Setup);
        (priority, before, cell)
    }

    fn prior_class(s: &Spec) -> (u8, bool) {
        let weight = match s.prior {
            PriorRole::Free => 0,
            PriorRole::HigherHarmonic => 1,
            _ if s.unit == Unit::Rad => 2,
            _ => 3,
        };
        (weight, s.prior == PriorRole::Geometry)
    }

    #[test]
    fn every_spec_reads_as_the_policy_tables_did() {
        let robot = RobotFile::parse(IRB120_NOMINAL, "irb120").unwrap();
        let nominal = links_of(&robot);
        let mut checked = 0;
        for measurement in [Measurement::Cable, Measurement::Point, Measurement::Pose] {
            for model in [ModelKind::Dh, ModelKind::Hayati] {
                for order in [1, 3] {
                    let layout =
                        Layout::for_recordings(model, &nominal, 3, measurement, order, &[0, 1, 1]);
                    let tracker = measurement != Measurement::Cable;
                    for (j, p) in layout.params.iter().enumerate() {
                        let (g, a, s) = (p.group, p.is_angle, &p.spec);
                        let u = s.unit;
                        let units = (u.display_scale(), u.name(), u.solver_scale(), u.si_scale());
                        assert_eq!(units, units_table(g, a), "{}", p.name);
                        assert_eq!(layout.unit(j), units_table(g, a).1);
                        let start = s.bound.centre == Centre::Start;
                        assert_eq!(
                            (start, s.bound.half_width),
                            bounds_table(g, a),
                            "{}",
                            p.name
                        );
                        assert_eq!(prior_class(s), prior_table(g, a, tracker), "{}", p.name);
                        let roles = (s.priority, s.before, s.cell);
                        assert_eq!(roles, roles_table(g, tracker), "{}", p.name);
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 500, "{checked}");
    }
}
