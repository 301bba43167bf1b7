//! Joint angles from CSV, as people write them: one pose per row, `#` comments, an optional
//! header row, `,` or `;` as the delimiter (found from the first line; with `;`, decimal
//! commas), and optionally a name before the angles. The pose plans of `acquire --poses`
//! and the targets of `calibrate compensate` both read this way; each checks the number of
//! angles and their limits itself.

/// One row of numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct JointRow {
    /// Line in the file (1-based).
    pub line: u64,
    /// The leading name, when names are allowed and the row has one.
    pub name: Option<String>,
    pub values: Vec<f64>,
}

/// A row that is not CSV, or not numbers (after an optional name): its line and why, or
/// its fields joined by `,`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JointCsvError {
    NotCsv { line: u64, message: String },
    NotNumbers { line: u64, text: String },
}

/// The 1-based line of `text` that a CSV record at `pos` starts on, counted from its byte
/// offset (the csv crate's own line count is one short after `\r\n` line ends, which
/// spreadsheets write and the RobotCali files have). Every CSV reader of the project
/// names lines by it.
pub fn line_of(text: &str, pos: &csv::Position) -> u64 {
    // After `\r\n` (and blank lines) the csv crate starts the next record at a line end
    // before it: the record is where its first character is.
    let bytes = text.as_bytes();
    let mut end = usize::try_from(pos.byte()).map_or(bytes.len(), |b| b.min(bytes.len()));
    while end < bytes.len() && matches!(bytes[end], b'\r' | b'\n') {
        end += 1;
    }
    1 + bytes[..end].iter().filter(|&&b| b == b'\n').count() as u64
}

/// Every non-blank row of `text`; a first row that is not numbers is taken for a header.
/// With `names`, a row whose first field is not a number and whose others are has that
/// field as its name.
pub fn joint_rows(text: &str, names: bool) -> Result<Vec<JointRow>, JointCsvError> {
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .unwrap_or("");
    let semicolon = first.contains(';') && !first.contains(',');
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(if semicolon { b';' } else { b',' })
        .has_headers(false)
        .flexible(true)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let number = |f: &str| {
        let f = f.trim();
        if semicolon {
            f.replace(',', ".").parse::<f64>().ok()
        } else {
            f.parse::<f64>().ok()
        }
    };
    let mut rows = Vec::new();
    for (k, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| JointCsvError::NotCsv {
            line: e.position().map_or(0, |p| line_of(text, p)),
            message: e.to_string(),
        })?;
        let line = rec.position().map_or(0, |p| line_of(text, p));
        let fields: Vec<&str> = rec.iter().collect();
        if fields.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        let all: Option<Vec<f64>> = fields.iter().map(|f| number(f)).collect();
        let named = || -> Option<Vec<f64>> {
            let rest: Option<Vec<f64>> = fields[1..].iter().map(|f| number(f)).collect();
            rest.filter(|_| names && fields.len() > 1 && number(fields[0]).is_none())
        };
        let row = match (all, named()) {
            (Some(values), _) => JointRow {
                line,
                name: None,
                values,
            },
            (None, Some(values)) => JointRow {
                line,
                name: Some(fields[0].trim().to_string()),
                values,
            },
            (None, None) if k == 0 && rows.is_empty() => continue, // the header
            (None, None) => {
                return Err(JointCsvError::NotNumbers {
                    line,
                    text: fields.join(","),
                });
            }
        };
        rows.push(row);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_with_headers_comments_names_and_decimal_commas() {
        let rows = joint_rows("# plan\nq1,q2\n1,2.5\n\n3,4\n", false).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].line, rows[0].values.clone()), (3, vec![1.0, 2.5]));
        let rows = joint_rows("name;q1;q2\nhome;0;1,5\n", true).unwrap();
        assert_eq!(rows[0].name.as_deref(), Some("home"));
        assert_eq!(rows[0].values, [0.0, 1.5]);
        // Without names a named row is not numbers; so is a bad field after the header.
        let e = joint_rows("q1,q2\nhome,1,2\n", false).unwrap_err();
        assert_eq!(
            e,
            JointCsvError::NotNumbers {
                line: 2,
                text: "home,1,2".into()
            }
        );
        let e = joint_rows("q1,q2\n1,2\n1,x\n", true).unwrap_err();
        assert_eq!(
            e,
            JointCsvError::NotNumbers {
                line: 3,
                text: "1,x".into()
            }
        );
    }

    #[test]
    fn crlf_rows_are_on_the_lines_of_the_file() {
        let text = "q1,q2\r\n1,2\r\n\r\n3,x\r\n";
        let e = joint_rows(text, false).unwrap_err();
        assert_eq!(
            e,
            JointCsvError::NotNumbers {
                line: 4,
                text: "3,x".into()
            }
        );
    }
}
