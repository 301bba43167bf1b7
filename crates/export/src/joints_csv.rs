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
/// names lines by it; one that names every record uses a [`LineCounter`] instead, which
/// does the same in one pass.
pub fn line_of(text: &str, pos: &csv::Position) -> u64 {
    LineCounter::new(text).line_of(pos)
}

/// [`line_of`] for the records of one text in order: each call counts on from the last,
/// so naming every record of a file is linear in its size, not quadratic.
#[derive(Debug, Clone)]
pub struct LineCounter<'a> {
    bytes: &'a [u8],
    /// Byte offset counted up to, and the newlines before it.
    end: usize,
    newlines: u64,
    /// Bytes looked at so far, over all calls.
    scanned: u64,
}

impl<'a> LineCounter<'a> {
    pub fn new(text: &'a str) -> LineCounter<'a> {
        LineCounter {
            bytes: text.as_bytes(),
            end: 0,
            newlines: 0,
            scanned: 0,
        }
    }

    /// How many bytes the counter has looked at so far: for records asked in order, never
    /// more than the text's length.
    pub fn bytes_scanned(&self) -> u64 {
        self.scanned
    }

    /// The 1-based line a record at `pos` starts on (a position before the last one asked
    /// counts again from the start).
    pub fn line_of(&mut self, pos: &csv::Position) -> u64 {
        let bytes = self.bytes;
        // After `\r\n` (and blank lines) the csv crate starts the next record at a line
        // end before it: the record is where its first character is.
        let mut end = usize::try_from(pos.byte()).map_or(bytes.len(), |b| b.min(bytes.len()));
        while end < bytes.len() && matches!(bytes[end], b'\r' | b'\n') {
            end += 1;
        }
        if end < self.end {
            (self.end, self.newlines) = (0, 0);
        }
        self.newlines += bytes[self.end..end].iter().filter(|&&b| b == b'\n').count() as u64;
        self.scanned += (end - self.end) as u64;
        self.end = end;
        1 + self.newlines
    }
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
    let mut lines = LineCounter::new(text);
    for (k, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| JointCsvError::NotCsv {
            line: e.position().map_or(0, |p| line_of(text, p)),
            message: e.to_string(),
        })?;
        let line = rec.position().map_or(0, |p| lines.line_of(p));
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
    fn every_record_of_a_crlf_file_is_named_in_one_pass() {
        let mut text = String::from("q1,q2\r\n\r\n");
        for k in 0..2000 {
            text.push_str(&format!("{k},1\r\n"));
            if k % 7 == 0 {
                text.push_str("\r\n");
            }
        }
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(text.as_bytes());
        let mut lines = LineCounter::new(&text);
        let mut last = 0;
        for rec in reader.records() {
            let rec = rec.unwrap();
            let pos = rec.position().unwrap();
            let line = lines.line_of(pos);
            // The same line as counting from the start, and the row's own first character
            // is on that line.
            assert_eq!(line, line_of(&text, pos));
            let start = text.lines().nth(line as usize - 1).unwrap();
            assert!(start.starts_with(&rec[0]), "line {line}: {start:?}");
            assert!(line > last);
            last = line;
        }
        assert!(lines.bytes_scanned() <= text.len() as u64);
        // Asked out of order, it counts again and is still right.
        let first = csv::Position::new();
        assert_eq!(lines.line_of(&first), 1);
    }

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
