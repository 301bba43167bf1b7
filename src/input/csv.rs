//! The RobotCali CSV format: header `x,y,z,q1,...,qN,L` (degrees and mm), an optional
//! integer `session` column; x, y, z are optional. Other columns are ignored.

use super::{Dataset, InputError, Point};

/// Parses CSV text. `origin` names the file in errors; `default_session` labels the points
/// when there is no `session` column.
pub fn parse_csv(
    text: &str,
    origin: &str,
    joints: usize,
    default_session: &str,
) -> Result<Dataset, InputError> {
    let err = |line: usize, column: Option<&str>, message: String| InputError {
        file: origin.to_string(),
        line: Some(line),
        column: column.map(str::to_string),
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((h_idx, header)) = lines.next() else {
        return Err(InputError::file(origin, "empty file: no header"));
    };
    let names: Vec<String> = header
        .trim_start_matches('\u{feff}')
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(err(h_idx + 1, Some(n), "duplicate column in header".into()));
        }
    }
    let find = |name: &str| names.iter().position(|n| n == name);
    let mut q_cols = Vec::with_capacity(joints);
    for j in 1..=joints {
        let name = format!("q{j}");
        q_cols
            .push(find(&name).ok_or_else(|| err(h_idx + 1, Some(&name), "missing column".into()))?);
    }
    let l_col = find("L").ok_or_else(|| err(h_idx + 1, Some("L"), "missing column".into()))?;
    let xyz_cols = match (find("x"), find("y"), find("z")) {
        (Some(x), Some(y), Some(z)) => Some([x, y, z]),
        _ => None,
    };
    let session_col = find("session");

    let mut data = Dataset::default();
    for (idx, line) in lines {
        let lineno = idx + 1;
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(err(
                lineno,
                None,
                format!("expected {} cells, found {}", names.len(), cells.len()),
            ));
        }
        let number = |col: usize| -> Result<f64, InputError> {
            let cell = cells[col];
            match cell.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(err(
                    lineno,
                    Some(&names[col]),
                    format!("value {cell:?} is not finite"),
                )),
                Err(_) => Err(err(
                    lineno,
                    Some(&names[col]),
                    format!("{cell:?} is not a number"),
                )),
            }
        };
        let q = q_cols
            .iter()
            .map(|&c| number(c).map(f64::to_radians))
            .collect::<Result<Vec<_>, _>>()?;
        let length = number(l_col)?;
        let xyz = match xyz_cols {
            Some([x, y, z]) => Some([number(x)?, number(y)?, number(z)?]),
            None => None,
        };
        let label = match session_col {
            Some(c) => {
                let cell = cells[c];
                let id: i64 = cell.parse().map_err(|_| {
                    err(
                        lineno,
                        Some("session"),
                        format!("{cell:?} is not an integer"),
                    )
                })?;
                id.to_string()
            }
            None => default_session.to_string(),
        };
        let session = data.session_index(&label);
        data.points.push(Point {
            q,
            length,
            session,
            xyz,
        });
    }
    if data.points.is_empty() {
        return Err(InputError::file(origin, "no data rows"));
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "x,y,z,q1,q2,q3,q4,q5,q6,L\n";

    #[test]
    fn reads_robotcali_rows_in_radians() {
        let text = format!("{HEAD}106.2,-451.9,498.9,-74.5,33.9,-30.8,-15.1,80.5,-59.7,509.19\n");
        let d = parse_csv(&text, "a.csv", 6, "s").unwrap();
        assert_eq!(d.points.len(), 1);
        assert!((d.points[0].q[0] - (-74.5f64).to_radians()).abs() < 1e-15);
        assert_eq!(d.points[0].length, 509.19);
        assert_eq!(d.points[0].xyz, Some([106.2, -451.9, 498.9]));
        assert_eq!(d.sessions, vec!["s".to_string()]);
    }

    #[test]
    fn names_line_and_column_of_bad_cells() {
        let text = format!("{HEAD}1,2,3,4,5,6,7,8,9,10\n1,2,3,4,5,abc,7,8,9,10\n");
        let e = parse_csv(&text, "a.csv", 6, "s").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(3), Some("q3")));
        let text = format!("{HEAD}1,2,3,4,5,6,7,8,9,NaN\n");
        let e = parse_csv(&text, "a.csv", 6, "s").unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (Some(2), Some("L")));
        assert!(e.to_string().starts_with("a.csv:2 (column L)"), "{e}");
    }

    #[test]
    fn refuses_missing_and_duplicate_columns() {
        let e = parse_csv("q1,q2,q3,q4,q5,L\n1,2,3,4,5,6\n", "b.csv", 6, "s").unwrap_err();
        assert_eq!(e.column.as_deref(), Some("q6"));
        let e = parse_csv("q1,q1,q2,q3,q4,q5,q6,L\n", "b.csv", 6, "s").unwrap_err();
        assert!(e.message.contains("duplicate"), "{e}");
        let e = parse_csv("q1,q2,q3,q4,q5,q6\n", "b.csv", 6, "s").unwrap_err();
        assert_eq!(e.column.as_deref(), Some("L"));
    }

    #[test]
    fn session_column_makes_sessions() {
        let text =
            "q1,q2,q3,q4,q5,q6,L,session\n0,0,0,0,0,0,1,3\n0,0,0,0,0,0,1,5\n0,0,0,0,0,0,1,3\n";
        let d = parse_csv(text, "c.csv", 6, "s").unwrap();
        assert_eq!(d.sessions, vec!["3".to_string(), "5".to_string()]);
        assert_eq!(
            d.points.iter().map(|p| p.session).collect::<Vec<_>>(),
            vec![0, 1, 0]
        );
        let e = parse_csv(
            "q1,q2,q3,q4,q5,q6,L,session\n0,0,0,0,0,0,1,2.5\n",
            "c.csv",
            6,
            "s",
        )
        .unwrap_err();
        assert_eq!(e.column.as_deref(), Some("session"));
    }
}
