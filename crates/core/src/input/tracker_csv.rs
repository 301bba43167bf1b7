//! Mapped exports: a CSV (a laser tracker's, a ball-bar's) whose columns a small TOML
//! mapping file names (see config/mappings/ for ready ones and docs/calibrate.md for every
//! key).
//!
//! ```toml
//! delimiter = ";"            # or ","
//! decimal_comma = true       # numbers written as 12,5
//! [joints]
//! columns = ["q1", "q2", "q3", "q4", "q5", "q6"]
//! unit = "rad"               # or "deg"; or units = ["rad", ..., "deg"] per joint
//! [position]
//! columns = ["x", "y", "z"]
//! unit = "mm"                # or "m"
//! [orientation]              # optional: makes the measurement a pose
//! columns = ["rx", "ry", "rz"]
//! convention = "euler"       # or "quaternion" (columns x, y, z, w)
//! sequence = "xyz"           # lower case: about fixed axes; upper case (XYZ): moving axes
//! unit = "deg"               # or "rad" (Euler angles)
//! [std]                      # optional: the rows' own standard deviations
//! position = ["sx", "sy", "sz"]     # same unit as the position; combined as their RMS
//! orientation = ["srx", "sry", "srz"]
//! [labels]                   # optional
//! session = "setup"          # a tracker placement; default: one per file
//! group = ["gx", "gy", "gz"] # a pose group: rows with equal values in these columns
//! ```
//!
//! A ball-bar (a bar of known length between a ball fixed in the cell and a ball on the
//! flange) maps a distance instead of a position:
//!
//! ```toml
//! [distance]
//! column = "deviation"       # the bar's reading: its length less the nominal
//! unit = "mm"                # or "m"
//! nominal_mm = 150.0         # the bar's nominal length, or one per row:
//! # nominal_column = "bar_mm"  (mm)
//! [labels]
//! session = "setup"          # a setup: the fixed ball placed anew
//! ```
//!
//! A row with an empty or unreadable field in a mapped column is refused naming its line
//! and column: a tracker reading with a hole in it is not a measurement.

use super::{Dataset, InputError, Point};
use cablecal_model::point::{Reading, ReadingKind, Target};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};
use serde::Deserialize;

/// A column mapping file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapping {
    #[serde(default = "comma")]
    pub delimiter: String,
    #[serde(default)]
    pub decimal_comma: bool,
    pub joints: Joints,
    /// A tracker's target position, or
    pub position: Option<Position>,
    /// a ball-bar's distance.
    pub distance: Option<Distance>,
    pub orientation: Option<Orientation>,
    #[serde(default)]
    pub std: Deviations,
    #[serde(default)]
    pub labels: Labels,
}

fn comma() -> String {
    ",".into()
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joints {
    pub columns: Vec<String>,
    /// One unit for all joints (`rad` or `deg`).
    pub unit: Option<String>,
    /// Or one per joint.
    pub units: Option<Vec<String>>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Position {
    pub columns: [String; 3],
    #[serde(default = "mm")]
    pub unit: String,
}

fn mm() -> String {
    "mm".into()
}

/// A ball-bar's reading: the bar's length less its nominal length, which the mapping
/// gives for every row (`nominal_mm`) or names a column of (`nominal_column`, mm).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Distance {
    pub column: String,
    #[serde(default = "mm")]
    pub unit: String,
    pub nominal_mm: Option<f64>,
    pub nominal_column: Option<String>,
}

/// The longest nominal bar a mapping may give, mm (a bar of 10 m is a typing error).
const MAX_BAR_MM: f64 = 1e4;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Orientation {
    pub columns: Vec<String>,
    pub convention: String,
    pub sequence: Option<String>,
    pub unit: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deviations {
    pub position: Option<Vec<String>>,
    pub orientation: Option<Vec<String>>,
}

#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Labels {
    pub session: Option<String>,
    pub group: Option<GroupColumns>,
}

/// One column or several whose values together name a group.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum GroupColumns {
    One(String),
    Many(Vec<String>),
}

/// How an orientation is written, resolved from the mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Turn {
    /// Axes (0, 1, 2 for x, y, z) in the order written; about fixed axes or moving ones;
    /// radians per unit.
    Euler([usize; 3], bool, f64),
    /// Columns x, y, z, w.
    Quaternion,
}

impl Mapping {
    /// Parses a mapping file's text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Mapping, InputError> {
        let m: Mapping =
            toml::from_str(text).map_err(|e| InputError::file(origin, e.to_string()))?;
        m.check(origin)?;
        Ok(m)
    }

    fn check(&self, origin: &str) -> Result<(), InputError> {
        let bad = |msg: String| Err(InputError::file(origin, msg));
        if self.delimiter.len() != 1 {
            return bad(format!(
                "delimiter {:?} must be one character",
                self.delimiter
            ));
        }
        if self.joint_units().is_none() {
            return bad("joints: give `unit` (rad or deg) or one of `units` per column".into());
        }
        match (&self.position, &self.distance) {
            (Some(p), None) if length_unit(&p.unit).is_none() => {
                return bad(format!("position.unit {:?}: expected mm or m", p.unit));
            }
            (Some(_), None) => {}
            (None, Some(d)) => check_distance(d).map_err(|m| InputError::file(origin, m))?,
            _ => return bad("map either a [position] or a [distance], not both".into()),
        }
        if self.distance.is_some()
            && (self.orientation.is_some() || self.std != Deviations::default())
        {
            return bad("a [distance] has no [orientation] or [std]".into());
        }
        if let Some(o) = &self.orientation {
            turn_of(o).map_err(|m| InputError::file(origin, format!("orientation: {m}")))?;
        }
        Ok(())
    }

    /// Radians per unit of every joint.
    fn joint_units(&self) -> Option<Vec<f64>> {
        let j = &self.joints;
        let units = match (&j.unit, &j.units) {
            (Some(u), None) => vec![u.clone(); j.columns.len()],
            (None, Some(us)) if us.len() == j.columns.len() => us.clone(),
            _ => return None,
        };
        units.iter().map(|u| angle_unit(u)).collect()
    }

    /// Whether the mapping reads orientations (the measurement is then a pose).
    pub fn has_orientation(&self) -> bool {
        self.orientation.is_some()
    }

    /// What one row's reading is.
    pub fn reading(&self) -> ReadingKind {
        match (&self.distance, &self.orientation) {
            (Some(_), _) => ReadingKind::Length,
            (None, Some(_)) => ReadingKind::PositionAndTurn,
            (None, None) => ReadingKind::Position,
        }
    }
}

/// A distance's unit and nominal length: one of `nominal_mm` (above 0, at most
/// [`MAX_BAR_MM`]) and `nominal_column`.
fn check_distance(d: &Distance) -> Result<(), String> {
    if length_unit(&d.unit).is_none() {
        return Err(format!("distance.unit {:?}: expected mm or m", d.unit));
    }
    match (d.nominal_mm, &d.nominal_column) {
        (Some(l), None) if l > 0.0 && l <= MAX_BAR_MM => Ok(()),
        (Some(l), None) => Err(format!(
            "distance.nominal_mm {l}: a bar's length above 0 and at most {MAX_BAR_MM} mm"
        )),
        (None, Some(_)) => Ok(()),
        _ => Err("distance: give `nominal_mm` or `nominal_column`, one of them".into()),
    }
}

fn angle_unit(u: &str) -> Option<f64> {
    match u {
        "rad" => Some(1.0),
        "deg" => Some(1f64.to_radians()),
        _ => None,
    }
}

fn length_unit(u: &str) -> Option<f64> {
    match u {
        "mm" => Some(1.0),
        "m" => Some(1000.0),
        _ => None,
    }
}

fn turn_of(o: &Orientation) -> Result<Turn, String> {
    match o.convention.as_str() {
        "quaternion" if o.columns.len() == 4 => Ok(Turn::Quaternion),
        "quaternion" => Err("a quaternion needs 4 columns (x, y, z, w)".into()),
        "euler" if o.columns.len() == 3 => {
            let seq = o
                .sequence
                .as_deref()
                .ok_or("euler needs a `sequence`, e.g. \"xyz\"")?;
            let fixed = seq.chars().all(|c| c.is_ascii_lowercase());
            let moving = seq.chars().all(|c| c.is_ascii_uppercase());
            let axes: Vec<usize> = seq
                .to_ascii_lowercase()
                .chars()
                .filter_map(|c| "xyz".find(c))
                .collect();
            let unit = o
                .unit
                .as_deref()
                .map_or(Some(1f64.to_radians()), angle_unit);
            match (axes.as_slice(), fixed || moving, unit) {
                (&[a, b, c], true, Some(u)) if a != b && b != c => {
                    Ok(Turn::Euler([a, b, c], fixed, u))
                }
                (_, _, None) => Err(format!("unit {:?}: expected deg or rad", o.unit)),
                _ => Err(format!(
                    "sequence {seq:?}: three axes of x, y, z, all lower or all upper case"
                )),
            }
        }
        "euler" => Err("euler needs 3 columns".into()),
        c => Err(format!("convention {c:?}: expected euler or quaternion")),
    }
}

/// How far from 1 a quaternion's length may be: exports round to a few digits, and a
/// length much off 1 is not an orientation at all (an empty or zeroed reading).
const QUATERNION_NORM_TOLERANCE: f64 = 0.01;

/// The rotation of one row's orientation values; an error for a quaternion whose length is
/// not 1.
fn rotation_of(turn: Turn, v: &[f64]) -> Result<Matrix3<f64>, String> {
    match turn {
        Turn::Quaternion => {
            let q = Quaternion::new(v[3], v[0], v[1], v[2]);
            if (q.norm() - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(format!(
                    "quaternion ({}, {}, {}, {}) has length {:.4}, not 1",
                    v[0],
                    v[1],
                    v[2],
                    v[3],
                    q.norm()
                ));
            }
            Ok(UnitQuaternion::from_quaternion(q)
                .to_rotation_matrix()
                .into_inner())
        }
        Turn::Euler(axes, fixed, unit) => {
            let r = |k: usize| Rotation3::from_axis_angle(&Vector3::ith_axis(axes[k]), v[k] * unit);
            let m = if fixed {
                r(2) * r(1) * r(0)
            } else {
                r(0) * r(1) * r(2)
            };
            Ok(m.into_inner())
        }
    }
}

/// Where each mapped column is in the header.
struct Columns {
    q: Vec<usize>,
    pos: Vec<usize>,
    /// A distance's reading and nominal length columns.
    distance: Vec<usize>,
    turn: Vec<usize>,
    std_pos: Vec<usize>,
    std_turn: Vec<usize>,
    session: Option<usize>,
    group: Vec<usize>,
}

fn locate(header: &csv::StringRecord, m: &Mapping, origin: &str) -> Result<Columns, InputError> {
    let find = |name: &String| {
        let mut at = header.iter().enumerate().filter(|(_, h)| h.trim() == name);
        match (at.next(), at.next()) {
            (Some((c, _)), None) => Ok(c),
            (Some(_), Some(_)) => Err(InputError::file(
                origin,
                format!("the header has the column {name:?} (named by the mapping) more than once"),
            )),
            (None, _) => Err(InputError::file(
                origin,
                format!("the header has no column {name:?} (named by the mapping)"),
            )),
        }
    };
    let all = |names: &[String]| names.iter().map(find).collect::<Result<Vec<_>, _>>();
    let group = match &m.labels.group {
        None => Vec::new(),
        Some(GroupColumns::One(c)) => vec![find(c)?],
        Some(GroupColumns::Many(cs)) => all(cs)?,
    };
    Ok(Columns {
        q: all(&m.joints.columns)?,
        pos: m
            .position
            .as_ref()
            .map_or(Ok(Vec::new()), |p| all(&p.columns))?,
        distance: match &m.distance {
            None => Vec::new(),
            Some(d) => [Some(&d.column), d.nominal_column.as_ref()]
                .into_iter()
                .flatten()
                .map(find)
                .collect::<Result<_, _>>()?,
        },
        turn: m
            .orientation
            .as_ref()
            .map_or(Ok(Vec::new()), |o| all(&o.columns))?,
        std_pos: m.std.position.as_deref().map_or(Ok(Vec::new()), all)?,
        std_turn: m.std.orientation.as_deref().map_or(Ok(Vec::new()), all)?,
        session: m.labels.session.as_ref().map(find).transpose()?,
        group,
    })
}

/// Reads a tracker export `text` (from `origin`) as `mapping` says. `default_session`
/// labels the rows when no session column is mapped; group labels are prefixed with it.
pub fn parse_tracker_csv(
    text: &str,
    origin: &str,
    mapping: &Mapping,
    limits_deg: &[(f64, f64)],
    default_session: &str,
) -> Result<Dataset, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(mapping.delimiter.as_bytes()[0])
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| InputError::file(origin, format!("cannot read the header: {e}")))?
        .clone();
    let cols = locate(&header, mapping, origin)?;
    if !limits_deg.is_empty() && cols.q.len() != limits_deg.len() {
        let msg = format!(
            "the mapping names {} joints, the robot has {}",
            cols.q.len(),
            limits_deg.len()
        );
        return Err(InputError::file(origin, msg));
    }
    let mut data = Dataset::default();
    let mut lines = super::csv::Lines::new(text);
    for record in reader.records() {
        let record = record.map_err(|e| InputError {
            line: e.position().map(|p| super::csv::line_of(text, p)),
            ..InputError::file(origin, format!("unreadable row: {e}"))
        })?;
        let line = record.position().map_or(0, |p| lines.at(p));
        if record.iter().all(str::is_empty) {
            continue;
        }
        let row = Row {
            record: &record,
            header: &header,
            origin,
            line,
            decimal_comma: mapping.decimal_comma,
        };
        let point = read_point(&row, mapping, &cols, limits_deg, &mut data, default_session)?;
        data.points.push(point);
    }
    if data.points.is_empty() {
        return Err(InputError::file(origin, "no data rows"));
    }
    Ok(data)
}

/// One data row and where it is.
struct Row<'a> {
    record: &'a csv::StringRecord,
    header: &'a csv::StringRecord,
    origin: &'a str,
    line: usize,
    decimal_comma: bool,
}

impl Row<'_> {
    fn err(&self, c: usize, message: String) -> InputError {
        InputError {
            file: self.origin.to_string(),
            line: Some(self.line),
            column: Some(self.header.get(c).unwrap_or("?").to_string()),
            message,
        }
    }

    fn text(&self, c: usize) -> Result<&str, InputError> {
        match self.record.get(c) {
            Some(v) if !v.is_empty() => Ok(v),
            _ => Err(self.err(c, "missing value".into())),
        }
    }

    fn number(&self, c: usize) -> Result<f64, InputError> {
        let raw = self.text(c)?;
        let v = if self.decimal_comma {
            raw.replace(',', ".")
        } else {
            raw.to_string()
        };
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.err(c, format!("{raw:?} is not a finite number"))),
        }
    }

    fn numbers(&self, cols: &[usize]) -> Result<Vec<f64>, InputError> {
        cols.iter().map(|&c| self.number(c)).collect()
    }

    /// The numbers of `cols` times `scale`, each refused unless `ok` (naming the column
    /// and what a value must be).
    fn checked(
        &self,
        cols: &[usize],
        scale: f64,
        ok: impl Fn(f64) -> bool,
        must: &str,
    ) -> Result<Vec<f64>, InputError> {
        cols.iter()
            .map(|&c| {
                let v = self.number(c)? * scale;
                match ok(v) {
                    true => Ok(v),
                    false => Err(self.err(c, format!("{v} is not {must}"))),
                }
            })
            .collect()
    }
}

/// The largest position a tracker export may hold, mm (1 km: no tracker measures further;
/// beyond it a value is a unit or export error, and squares of it overflow the fit).
pub const MAX_POSITION_MM: f64 = 1e6;

/// The largest standard deviation a row may give, mm or degrees.
const MAX_STD_MM: f64 = 1e4;
const MAX_STD_DEG: f64 = 180.0;

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

/// The joints of a row in radians, each within the robot's limits (`limits_deg`).
fn read_joints(
    row: &Row<'_>,
    m: &Mapping,
    cols: &Columns,
    limits_deg: &[(f64, f64)],
) -> Result<Vec<f64>, InputError> {
    let units = m.joint_units().unwrap_or_default();
    let mut q = Vec::with_capacity(cols.q.len());
    for (j, (&c, u)) in cols.q.iter().zip(&units).enumerate() {
        let v = row.number(c)? * u;
        if let Some(&(lo, hi)) = limits_deg.get(j) {
            let deg = v.to_degrees();
            if deg < lo - 1e-9 || deg > hi + 1e-9 {
                return Err(row.err(
                    c,
                    format!(
                        "joint {} at {deg:.3} deg is outside its limits [{lo}, {hi}]",
                        j + 1
                    ),
                ));
            }
        }
        q.push(v);
    }
    Ok(q)
}

/// The row's own position (mm, `scale` per unit of the file) and orientation (degrees)
/// standard deviations, each the RMS of its columns, every value above 0 and bounded.
fn read_deviations(
    row: &Row<'_>,
    m: &Mapping,
    cols: &Columns,
    scale: f64,
) -> Result<(Option<f64>, Option<f64>), InputError> {
    let std_deg_unit = m
        .orientation
        .as_ref()
        .and_then(|o| o.unit.as_deref())
        .map_or(1.0, |u| if u == "rad" { 1f64.to_degrees() } else { 1.0 });
    let positive = |max: f64| move |v: f64| v > 0.0 && v <= max;
    let must =
        |max: f64, unit: &str| format!("a standard deviation above 0 and at most {max} {unit}");
    let sigma_mm = rms(&row.checked(
        &cols.std_pos,
        scale,
        positive(MAX_STD_MM),
        &must(MAX_STD_MM, "mm"),
    )?);
    let sigma_deg = rms(&row.checked(
        &cols.std_turn,
        std_deg_unit,
        positive(MAX_STD_DEG),
        &must(MAX_STD_DEG, "deg"),
    )?);
    Ok((sigma_mm, sigma_deg))
}

fn read_point(
    row: &Row<'_>,
    m: &Mapping,
    cols: &Columns,
    limits_deg: &[(f64, f64)],
    data: &mut Dataset,
    default_session: &str,
) -> Result<Point, InputError> {
    let q = read_joints(row, m, cols, limits_deg)?;
    let reading = match (&m.position, &m.distance) {
        (Some(p), _) => read_target(row, m, cols, length_unit(&p.unit).unwrap_or(1.0))?,
        (None, Some(d)) => read_distance(row, d, cols)?,
        (None, None) => {
            return Err(InputError::file(row.origin, "the mapping maps no reading"));
        }
    };
    let session = match cols.session {
        Some(c) => row.text(c)?.to_string(),
        None => default_session.to_string(),
    };
    let group: Vec<&str> = cols
        .group
        .iter()
        .map(|&c| row.text(c))
        .collect::<Result<_, _>>()?;
    let group = format!("{default_session}:{}", group.join("/"));
    Ok(Point {
        q,
        session: data.session_index(&session),
        xyz: None,
        group: data.group_index(&group),
        reading,
    })
}

/// A row's tracker reading: the target's position (`scale` mm per unit of the file), its
/// orientation when mapped, and the row's own deviations.
fn read_target(
    row: &Row<'_>,
    m: &Mapping,
    cols: &Columns,
    scale: f64,
) -> Result<Reading, InputError> {
    let p = row.checked(
        &cols.pos,
        scale,
        |v| v.abs() <= MAX_POSITION_MM,
        &format!("a position within {MAX_POSITION_MM} mm of the tracker (1 km)"),
    )?;
    let rotation = match &m.orientation {
        Some(o) => {
            let turn = turn_of(o).map_err(|e| row.err(cols.turn[0], e))?;
            let r = rotation_of(turn, &row.numbers(&cols.turn)?)
                .map_err(|e| row.err(cols.turn[0], e))?;
            Some(std::array::from_fn(|a| std::array::from_fn(|b| r[(a, b)])))
        }
        None => None,
    };
    let (sigma_mm, sigma_deg) = read_deviations(row, m, cols, scale)?;
    Ok(Reading::Target(Target {
        position: [p[0], p[1], p[2]],
        rotation,
        sigma_mm,
        sigma_deg,
    }))
}

/// A row's ball-bar reading as the whole distance between the balls: the nominal length
/// plus the reading, above 0 and at most [`MAX_BAR_MM`].
fn read_distance(row: &Row<'_>, d: &Distance, cols: &Columns) -> Result<Reading, InputError> {
    let scale = length_unit(&d.unit).unwrap_or(1.0);
    let reading = row.number(cols.distance[0])? * scale;
    let nominal = match d.nominal_mm {
        Some(l) => l,
        None => row.checked(
            &cols.distance[1..],
            1.0,
            |v| v > 0.0 && v <= MAX_BAR_MM,
            &format!("a bar's length above 0 and at most {MAX_BAR_MM} mm"),
        )?[0],
    };
    let length = nominal + reading;
    if !(length > 0.0 && length <= MAX_BAR_MM) {
        let msg = format!(
            "{reading} mm makes the bar {length} mm long: not above 0 and at most {MAX_BAR_MM} mm"
        );
        return Err(row.err(cols.distance[0], msg));
    }
    Ok(Reading::Length(length))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAPPING: &str = r#"
delimiter = ";"
decimal_comma = true
[joints]
columns = ["a", "b"]
unit = "rad"
[position]
columns = ["x", "y", "z"]
unit = "m"
[orientation]
columns = ["rx", "ry", "rz"]
convention = "euler"
sequence = "XYZ"
[labels]
group = ["x", "y"]
"#;

    const BAR: &str = r#"
[joints]
columns = ["a", "b"]
unit = "deg"
[distance]
column = "dr"
unit = "m"
nominal_column = "bar"
[labels]
session = "setup"
"#;

    #[test]
    fn a_ball_bar_reading_is_the_whole_distance_between_the_balls() {
        let m = Mapping::parse(BAR, "bar.toml").unwrap();
        assert_eq!(m.reading(), ReadingKind::Length);
        let text = "setup,a,b,dr,bar\ns1,10,20,0.0002,150\ns2,0,0,-0.001,300\n";
        let d = parse_tracker_csv(text, "b.csv", &m, &[], "f1").unwrap();
        assert_eq!(d.points[0].length(), Some(150.2));
        assert_eq!(d.points[1].length(), Some(299.0));
        assert_eq!(d.sessions.len(), 2);
        // A bar of no length, or one the reading makes absurd, is refused where it is.
        let text = "setup,a,b,dr,bar\ns1,0,0,0,150\ns1,0,0,0,0\n";
        let e = parse_tracker_csv(text, "b.csv", &m, &[], "f1").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("bar")));
        let text = "setup,a,b,dr,bar\ns1,0,0,-0.2,150\n";
        let e = parse_tracker_csv(text, "b.csv", &m, &[], "f1").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("dr")));
    }

    #[test]
    fn a_distance_mapping_names_one_reading_and_one_nominal_length() {
        let refused = |text: &str, what: &str| {
            let e = Mapping::parse(text, "bar.toml").unwrap_err().to_string();
            assert!(e.contains(what), "{e}");
        };
        refused(&BAR.replace("nominal_column = \"bar\"", ""), "nominal_mm");
        refused(
            &BAR.replace("nominal_column = \"bar\"", "nominal_mm = -5.0"),
            "above 0",
        );
        refused(
            &BAR.replace("unit = \"m\"", "unit = \"in\""),
            "distance.unit",
        );
        let both = format!("{BAR}[position]\ncolumns = [\"x\", \"y\", \"z\"]\n");
        refused(&both, "not both");
        let turn = format!("{BAR}[orientation]\ncolumns = [\"r\"]\nconvention = \"euler\"\n");
        refused(&turn, "no [orientation]");
        let none = BAR.replace(
            "[distance]\ncolumn = \"dr\"\nunit = \"m\"\nnominal_column = \"bar\"\n",
            "",
        );
        refused(&none, "either a [position] or a [distance]");
    }

    #[test]
    fn reads_decimal_commas_units_and_an_intrinsic_euler_turn() {
        let m = Mapping::parse(MAPPING, "map.toml").unwrap();
        let text = "a;b;x;y;z;rx;ry;rz\n0,5;-1;1;2;0,25;90;0;0\n0;0;1;2;3;0;90;0\n";
        let d = parse_tracker_csv(text, "t.csv", &m, &[], "f1").unwrap();
        assert_eq!(d.points.len(), 2);
        let t = d.points[0].target().copied().unwrap();
        assert_eq!(d.points[0].q, vec![0.5, -1.0]);
        assert_eq!(t.position, [1000.0, 2000.0, 250.0]);
        let r = t.rotation.unwrap();
        // 90 degrees about x: y goes to z.
        assert!((r[2][1] - 1.0).abs() < 1e-12 && r[1][1].abs() < 1e-12);
        assert_eq!(d.points[0].group, d.points[1].group);
    }

    #[test]
    fn refuses_a_row_with_a_hole_naming_its_line_and_column() {
        let m = Mapping::parse(MAPPING, "map.toml").unwrap();
        let text = "a;b;x;y;z;rx;ry;rz\n0;0;1;2;3;0;0;0\n0;;1;2;3;0;0;0\n";
        let e = parse_tracker_csv(text, "t.csv", &m, &[], "f1").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("b")));
        let bad = MAPPING.replace("\"XYZ\"", "\"XyZ\"");
        assert!(
            Mapping::parse(&bad, "map.toml")
                .unwrap_err()
                .to_string()
                .contains("sequence")
        );
        let text = "a;b;x;y;zz\n";
        assert!(
            parse_tracker_csv(text, "t.csv", &m, &[], "f1")
                .unwrap_err()
                .message
                .contains("\"z\"")
        );
    }

    #[test]
    fn reads_a_unit_quaternion_and_refuses_one_that_is_not() {
        let quaternion = MAPPING
            .replace(
                "[\"rx\", \"ry\", \"rz\"]",
                "[\"qx\", \"qy\", \"qz\", \"qw\"]",
            )
            .replace("convention = \"euler\"", "convention = \"quaternion\"")
            .replace("sequence = \"XYZ\"\n", "");
        let m = Mapping::parse(&quaternion, "map.toml").unwrap();
        // 90 degrees about z, rounded as an export writes it.
        let text = "a;b;x;y;z;qx;qy;qz;qw\n0;0;1;2;3;0;0;0,70711;0,70711\n";
        let d = parse_tracker_csv(text, "t.csv", &m, &[], "f1").unwrap();
        let r = d.points[0].target().copied().unwrap().rotation.unwrap();
        assert!(
            (r[1][0] - 1.0).abs() < 1e-9 && r[0][0].abs() < 1e-9,
            "{r:?}"
        );
        let text = "a;b;x;y;z;qx;qy;qz;qw\n0;0;1;2;3;0;0;0;1\n0;0;1;2;3;0;0;0;0\n";
        let e = parse_tracker_csv(text, "t.csv", &m, &[], "f1").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("qx")));
        assert!(e.message.contains("length 0.0000"), "{}", e.message);
    }

    /// The review's items 7, 8 and 9: standard deviations that are not, positions beyond
    /// any tracker, and a mapped column twice in the header, refused naming line and column.
    #[test]
    fn absurd_values_and_duplicate_columns_are_refused_where_they_are() {
        let with_std = format!("{MAPPING}[std]\nposition = [\"s\"]\n");
        let m = Mapping::parse(&with_std, "map.toml").unwrap();
        let row = |x: &str, s: &str| {
            format!("a;b;x;y;z;rx;ry;rz;s\n0;0;1;2;3;0;0;0;0,001\n0;0;{x};2;3;0;0;0;{s}\n")
        };
        assert!(parse_tracker_csv(&row("1", "0,0001"), "t.csv", &m, &[], "f1").is_ok());
        for (x, s, column) in [
            ("1", "-0,01", "s"),
            ("1", "0", "s"),
            ("1", "1e200", "s"),
            ("1e200", "0,001", "x"),
            ("1e4", "0,001", "x"),
        ] {
            let e = parse_tracker_csv(&row(x, s), "t.csv", &m, &[], "f1").unwrap_err();
            assert_eq!(
                (e.line, e.column.as_deref()),
                (Some(3), Some(column)),
                "{x} {s}: {e}"
            );
        }
        let twice = "a;b;x;y;z;rx;ry;x\n0;0;1;2;3;0;0;5\n";
        let e = parse_tracker_csv(twice, "t.csv", &m, &[], "f1").unwrap_err();
        assert!(
            e.message
                .contains("\"x\" (named by the mapping) more than once"),
            "{e}"
        );
    }
}
