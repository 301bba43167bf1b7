//! The RobotCali CSV format: header `x,y,z,q1,...,qN,L` (degrees and mm), an optional
//! integer `session` column and an optional `group` column (any label: the pose group the
//! row belongs to); x, y, z are optional. Other columns are ignored. Without a `group`
//! column, a run of consecutive rows with equal last three joints forms a group.
//!
//! Read with the `csv` crate: quoted fields, a `,` or `;` delimiter (found from the header
//! unless given) and, on request (or with `;`), decimal commas.

use super::{Dataset, InputError, Point, Reading};

/// A cable that changes by less than this over a whole file is a stuck sensor, mm.
pub const STUCK_SENSOR_MM: f64 = 0.5;

/// How a CSV file is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CsvFormat {
    /// The delimiter; `None` finds it from the header line (`;` if it has one and no `,`).
    pub delimiter: Option<u8>,
    /// Numbers written with a decimal comma (`12,5`); `None`: when the delimiter is `;`.
    pub decimal_comma: Option<bool>,
}

impl CsvFormat {
    /// The delimiter of `text`: as given, else from its first non-blank line.
    fn delimiter_of(&self, text: &str) -> u8 {
        self.delimiter.unwrap_or_else(|| {
            let header = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
            if header.contains(';') && !header.contains(',') {
                b';'
            } else {
                b','
            }
        })
    }
}

/// The columns a header names.
struct Header {
    names: Vec<String>,
    q: Vec<usize>,
    length: usize,
    xyz: Option<[usize; 3]>,
    session: Option<usize>,
    group: Option<usize>,
}

/// The 1-based line of `text` a record at `pos` starts on (see
/// [`cablecal_export::joints_csv::line_of`]).
pub(super) fn line_of(text: &str, pos: &csv::Position) -> usize {
    Lines::new(text).at(pos)
}

/// [`line_of`] for every record of one text, in one pass (see
/// [`cablecal_export::joints_csv::LineCounter`]).
pub(super) struct Lines<'a>(cablecal_export::joints_csv::LineCounter<'a>);

impl<'a> Lines<'a> {
    pub(super) fn new(text: &'a str) -> Lines<'a> {
        Lines(cablecal_export::joints_csv::LineCounter::new(text))
    }

    /// The 1-based line of the record at `pos`.
    pub(super) fn at(&mut self, pos: &csv::Position) -> usize {
        usize::try_from(self.0.line_of(pos)).unwrap_or(usize::MAX)
    }
}

/// Where a problem is: the file, and within it a line and a column.
struct At<'a> {
    origin: &'a str,
}

impl At<'_> {
    fn err(&self, line: usize, column: Option<&str>, message: String) -> InputError {
        InputError {
            file: self.origin.to_string(),
            line: Some(line),
            column: column.map(str::to_string),
            message,
        }
    }
}

/// What a missing column usually means, and the flag that reads such a file.
fn missing_column_hint(joints: usize) -> String {
    format!(
        "missing column: a cable CSV has q1..q{joints} and L; a laser-tracker export is read \
         with --mapping FILE (see config/mappings/), a robot with another number of joints \
         with --robot FILE"
    )
}

impl Header {
    /// Reads the header record (1-based `line`) of a file with `joints` joints.
    fn parse(
        fields: &csv::StringRecord,
        line: usize,
        joints: usize,
        at: &At,
    ) -> Result<Header, InputError> {
        let names: Vec<String> = fields
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let s = if k == 0 {
                    s.trim_start_matches('\u{feff}')
                } else {
                    s
                };
                s.trim().to_string()
            })
            .collect();
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return Err(at.err(line, Some(n), "duplicate column in header".into()));
            }
        }
        let find = |name: &str| names.iter().position(|n| n == name);
        let need = |name: &str| {
            find(name).ok_or_else(|| at.err(line, Some(name), missing_column_hint(joints)))
        };
        let q = (1..=joints)
            .map(|j| need(&format!("q{j}")))
            .collect::<Result<Vec<_>, _>>()?;
        let length = need("L")?;
        let xyz = match (find("x"), find("y"), find("z")) {
            (Some(x), Some(y), Some(z)) => Some([x, y, z]),
            _ => None,
        };
        let (session, group) = (find("session"), find("group"));
        Ok(Header {
            names,
            q,
            length,
            xyz,
            session,
            group,
        })
    }
}

/// One data row's cells, with what is needed to name a bad one.
struct Row<'a> {
    cells: Vec<&'a str>,
    line: usize,
    header: &'a Header,
    at: &'a At<'a>,
    decimal_comma: bool,
}

impl Row<'_> {
    fn err(&self, column: Option<&str>, message: String) -> InputError {
        self.at.err(self.line, column, message)
    }

    /// The finite number in column `col`.
    fn number(&self, col: usize) -> Result<f64, InputError> {
        let cell = self.cells[col];
        let name = Some(self.header.names[col].as_str());
        let text = if self.decimal_comma {
            std::borrow::Cow::Owned(cell.replace(',', "."))
        } else {
            std::borrow::Cow::Borrowed(cell)
        };
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.err(name, format!("value {cell:?} is not finite"))),
            Err(_) => Err(self.err(name, format!("{cell:?} is not a number"))),
        }
    }

    /// The joint angles (radians), each within its limits.
    fn joints(&self, limits_deg: &[(f64, f64)]) -> Result<Vec<f64>, InputError> {
        let mut q = Vec::with_capacity(limits_deg.len());
        for (j, (&c, &(lo, hi))) in self.header.q.iter().zip(limits_deg).enumerate() {
            let v = self.number(c)?;
            if v < lo || v > hi {
                return Err(self.err(
                    Some(&self.header.names[c]),
                    format!("{v} deg is outside joint {}'s limits {lo}..{hi} deg", j + 1),
                ));
            }
            q.push(v.to_radians());
        }
        Ok(q)
    }

    /// The session label: the integer in the `session` column, else `default`.
    fn session(&self, default: &str) -> Result<String, InputError> {
        let Some(c) = self.header.session else {
            return Ok(default.to_string());
        };
        let cell = self.cells[c];
        let id: i64 = cell
            .parse()
            .map_err(|_| self.err(Some("session"), format!("{cell:?} is not an integer")))?;
        Ok(id.to_string())
    }

    /// Adds the row to `data` as a point.
    fn push_to(
        &self,
        data: &mut Dataset,
        limits_deg: &[(f64, f64)],
        default_session: &str,
    ) -> Result<(), InputError> {
        let q = self.joints(limits_deg)?;
        let length = self.number(self.header.length)?;
        let xyz = match self.header.xyz {
            Some([x, y, z]) => Some([self.number(x)?, self.number(y)?, self.number(z)?]),
            None => None,
        };
        let session = data.session_index(&self.session(default_session)?);
        let group = match self.header.group {
            Some(c) if self.cells[c].is_empty() => {
                return Err(self.err(Some("group"), "empty group label".into()));
            }
            Some(c) => data.group_index(&format!("{default_session}:{}", self.cells[c])),
            None => 0,
        };
        data.points.push(Point {
            q,
            reading: Reading::Length(length),
            session,
            xyz,
            group,
        });
        Ok(())
    }
}

/// Refuses a file whose cable length barely changes: a stuck sensor. `lines` are the
/// points' line numbers.
fn refuse_stuck_sensor(data: &Dataset, lines: &[usize], at: &At) -> Result<(), InputError> {
    let (lo, hi) = data
        .points
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            let l = p.length().unwrap_or(f64::NAN);
            (lo.min(l), hi.max(l))
        });
    if data.points.len() >= 3 && hi - lo < STUCK_SENSOR_MM {
        return Err(at.err(
            lines[0],
            Some("L"),
            format!(
                "the cable length stays within {:.4} mm over all {} rows (lines {}-{}): a stuck sensor, not a calibration",
                hi - lo,
                data.points.len(),
                lines[0],
                lines[lines.len() - 1]
            ),
        ));
    }
    Ok(())
}

/// Parses CSV text. `origin` names the file in errors; `limits_deg` are the robot's joint
/// limits (one per joint, degrees), and a value outside them is refused; `default_session`
/// labels the points when there is no `session` column. The delimiter is found from the
/// header; see [`parse_csv_with`] to give it.
pub fn parse_csv(
    text: &str,
    origin: &str,
    limits_deg: &[(f64, f64)],
    default_session: &str,
) -> Result<Dataset, InputError> {
    parse_csv_with(
        text,
        origin,
        limits_deg,
        default_session,
        CsvFormat::default(),
    )
}

/// Whether every cell of `rec` is blank.
fn blank(rec: &csv::StringRecord) -> bool {
    rec.iter().all(|f| f.trim().is_empty())
}

/// Adds the point of `row`, which must have a cell per column of its header.
fn push_row(
    row: &Row<'_>,
    data: &mut Dataset,
    limits_deg: &[(f64, f64)],
    default_session: &str,
) -> Result<(), InputError> {
    if row.cells.len() != row.header.names.len() {
        let found = row.cells.len();
        let expected = row.header.names.len();
        return Err(row.err(None, format!("expected {expected} cells, found {found}")));
    }
    row.push_to(data, limits_deg, default_session)
}

/// As [`parse_csv`], in the given format.
pub fn parse_csv_with(
    text: &str,
    origin: &str,
    limits_deg: &[(f64, f64)],
    default_session: &str,
    format: CsvFormat,
) -> Result<Dataset, InputError> {
    let at = At { origin };
    let delimiter = format.delimiter_of(text);
    let decimal_comma = format.decimal_comma.unwrap_or(delimiter == b';');
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = reader.records();
    let record = |r: Option<Result<csv::StringRecord, csv::Error>>| match r {
        Some(Ok(rec)) => Ok(Some(rec)),
        Some(Err(e)) => {
            let line = e.position().map_or(0, |p| line_of(text, p));
            Err(at.err(line, None, format!("not CSV: {e}")))
        }
        None => Ok(None),
    };
    let header = loop {
        match record(records.next())? {
            Some(rec) if blank(&rec) => continue,
            Some(rec) => break rec,
            None => return Err(InputError::file(origin, "empty file: no header")),
        }
    };
    let header_line = header.position().map_or(1, |p| line_of(text, p));
    let header = Header::parse(&header, header_line, limits_deg.len(), &at)?;
    let mut data = Dataset::default();
    let mut lines_of_points = Vec::new();
    let mut lines = Lines::new(text);
    while let Some(rec) = record(records.next())? {
        if blank(&rec) {
            continue;
        }
        let row = Row {
            cells: rec.iter().map(str::trim).collect(),
            line: rec.position().map_or(0, |p| lines.at(p)),
            header: &header,
            at: &at,
            decimal_comma,
        };
        push_row(&row, &mut data, limits_deg, default_session)?;
        lines_of_points.push(row.line);
    }
    if data.points.is_empty() {
        return Err(InputError::file(origin, "no data rows"));
    }
    refuse_stuck_sensor(&data, &lines_of_points, &at)?;
    if header.group.is_none() {
        data.group_by_wrist_runs(default_session);
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "x,y,z,q1,q2,q3,q4,q5,q6,L\n";
    const LIMITS: [(f64, f64); 6] = [(-170.0, 170.0); 6];

    #[test]
    fn refuses_joints_outside_the_limits_and_a_stuck_sensor() {
        let text = format!("{HEAD}0,0,0,1,2,3,4,5,6,500\n0,0,0,1,2,3,4,175,6,501\n");
        let e = parse_csv(&text, "a.csv", &LIMITS, "s").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("q5")));
        assert!(e.to_string().contains("outside joint 5's limits"), "{e}");
        let text = format!("{HEAD}0,0,0,1,2,3,4,5,6,0\n0,0,0,2,2,3,4,5,6,0\n0,0,0,3,2,3,4,5,6,0\n");
        let e = parse_csv(&text, "a.csv", &LIMITS, "s").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("L")));
        assert!(e.to_string().contains("stuck sensor"), "{e}");
    }

    #[test]
    fn reads_robotcali_rows_in_radians() {
        let text = format!("{HEAD}106.2,-451.9,498.9,-74.5,33.9,-30.8,-15.1,80.5,-59.7,509.19\n");
        let d = parse_csv(&text, "a.csv", &LIMITS, "s").unwrap();
        assert_eq!(d.points.len(), 1);
        assert!((d.points[0].q[0] - (-74.5f64).to_radians()).abs() < 1e-15);
        assert_eq!(d.points[0].length(), Some(509.19));
        assert_eq!(d.points[0].xyz, Some([106.2, -451.9, 498.9]));
        assert_eq!(d.sessions, vec!["s".to_string()]);
    }

    #[test]
    fn groups_are_wrist_runs_or_the_group_column() {
        let text = format!(
            "{HEAD}0,0,0,1,2,3,4,5,6,500\n0,0,0,2,3,4,4,5,6,501\n0,0,0,1,2,3,4,5,7,502\n0,0,0,1,2,3,4,5,6,503\n"
        );
        let d = parse_csv(&text, "a.csv", &LIMITS, "f").unwrap();
        let g: Vec<usize> = d.points.iter().map(|p| p.group).collect();
        assert_eq!(g, vec![0, 0, 1, 2]);
        assert_eq!(d.groups.len(), 3);
        let text = "q1,q2,q3,q4,q5,q6,L,group\n0,0,0,0,0,0,1,a\n0,0,0,0,0,0,2,b\n0,0,0,0,0,0,3,a\n";
        let d = parse_csv(text, "c.csv", &LIMITS, "f").unwrap();
        let g: Vec<usize> = d.points.iter().map(|p| p.group).collect();
        assert_eq!(g, vec![0, 1, 0]);
        assert_eq!(d.groups, vec!["f:a".to_string(), "f:b".to_string()]);
    }

    #[test]
    fn names_line_and_column_of_bad_cells() {
        let text = format!("{HEAD}1,2,3,4,5,6,7,8,9,10\n1,2,3,4,5,abc,7,8,9,10\n");
        let e = parse_csv(&text, "a.csv", &LIMITS, "s").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("q3")));
        let text = format!("{HEAD}1,2,3,4,5,6,7,8,9,NaN\n");
        let e = parse_csv(&text, "a.csv", &LIMITS, "s").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("L")));
        assert!(e.to_string().starts_with("a.csv:2 (column L)"), "{e}");
    }

    #[test]
    fn crlf_files_name_the_same_lines_as_lf_files() {
        let lf = format!(
            "\n{HEAD}1,2,3,4,5,6,7,8,9,10\n\n1,2,3,4,5,6,7,8,9,10\n1,2,3,4,5,abc,7,8,9,10\n"
        );
        let crlf = lf.replace('\n', "\r\n");
        for text in [&lf, &crlf] {
            let e = parse_csv(text, "a.csv", &LIMITS, "s").unwrap_err();
            assert_eq!(
                (e.line, e.column.as_deref()),
                (Some(6), Some("q3")),
                "{text:?}"
            );
        }
    }

    #[test]
    fn refuses_missing_and_duplicate_columns() {
        let e = parse_csv("q1,q2,q3,q4,q5,L\n1,2,3,4,5,6\n", "b.csv", &LIMITS, "s").unwrap_err();
        assert_eq!(e.column.as_deref(), Some("q6"));
        let e = parse_csv("q1,q1,q2,q3,q4,q5,q6,L\n", "b.csv", &LIMITS, "s").unwrap_err();
        assert!(e.message.contains("duplicate"), "{e}");
        let e = parse_csv("q1,q2,q3,q4,q5,q6\n", "b.csv", &LIMITS, "s").unwrap_err();
        assert_eq!(e.column.as_deref(), Some("L"));
    }

    #[test]
    fn session_column_makes_sessions() {
        let text =
            "q1,q2,q3,q4,q5,q6,L,session\n0,0,0,0,0,0,1,3\n0,0,0,0,0,0,2,5\n0,0,0,0,0,0,3,3\n";
        let d = parse_csv(text, "c.csv", &LIMITS, "s").unwrap();
        assert_eq!(d.sessions, vec!["3".to_string(), "5".to_string()]);
        assert_eq!(
            d.points.iter().map(|p| p.session).collect::<Vec<_>>(),
            vec![0, 1, 0]
        );
        let e = parse_csv(
            "q1,q2,q3,q4,q5,q6,L,session\n0,0,0,0,0,0,1,2.5\n",
            "c.csv",
            &LIMITS,
            "s",
        )
        .unwrap_err();
        assert_eq!(e.column.as_deref(), Some("session"));
    }
}

#[cfg(test)]
mod format_tests {
    use super::*;

    const LIMITS: [(f64, f64); 6] = [(-165.0, 165.0); 6];

    fn rows(sep: &str, dec: &str) -> String {
        let mut t = format!("q1{sep}q2{sep}q3{sep}q4{sep}q5{sep}q6{sep}L\n");
        for k in 0..5 {
            t.push_str(&format!(
                "{k}{dec}5{sep}1{sep}2{sep}3{sep}4{sep}5{sep}50{k}{dec}25\n"
            ));
        }
        t
    }

    #[test]
    fn semicolons_and_decimal_commas_are_read_like_commas_and_points() {
        let plain = parse_csv(&rows(",", "."), "a.csv", &LIMITS, "s").unwrap();
        let european = parse_csv(&rows(";", ","), "b.csv", &LIMITS, "s").unwrap();
        assert_eq!(plain.points, european.points);
        assert!((plain.points[2].length().unwrap() - 502.25).abs() < 1e-12);
        let given = CsvFormat {
            delimiter: Some(b';'),
            decimal_comma: Some(true),
        };
        let again = parse_csv_with(&rows(";", ","), "c.csv", &LIMITS, "s", given).unwrap();
        assert_eq!(again.points, plain.points);
    }

    #[test]
    fn quoted_fields_are_fields() {
        let text = "\"q1\",q2,q3,q4,q5,q6,L,group\n0,0,0,0,0,0,500,\"a, b\"\n1,0,0,0,0,0,501,\"a, b\"\n2,0,0,0,0,0,502,c\n";
        let d = parse_csv(text, "q.csv", &LIMITS, "s").unwrap();
        assert_eq!(d.points.len(), 3);
        assert_eq!(d.groups, vec!["s:a, b".to_string(), "s:c".to_string()]);
    }

    #[test]
    fn errors_still_name_line_and_column() {
        let text = "q1;q2;q3;q4;q5;q6;L\n0;0;0;0;0;0;500\n0;0;x;0;0;0;501\n";
        let e = parse_csv(text, "e.csv", &LIMITS, "s")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("e.csv:3 (column q3)"), "{e}");
    }
}
