//! RAPID identifiers and comment text: the only things besides numbers that a written
//! module holds, so that nothing from an input (a target name, a robot name, a file name)
//! can become code.
//!
//! An identifier is a letter, then letters, digits and `_`, at most 32 characters, not a
//! reserved word, and RAPID compares identifiers without regard to case. A comment runs
//! from `!` to the end of its line: it is safe once it holds no line break, and it is kept
//! to printable ASCII so that it reads the same in RobotStudio's ISO 8859-1.

use std::collections::HashSet;

/// The longest identifier RAPID accepts.
pub const MAX_LEN: usize = 32;

/// RAPID's reserved words (upper case).
const RESERVED: [&str; 58] = [
    "ALIAS",
    "AND",
    "BACKWARD",
    "CASE",
    "CONNECT",
    "CONST",
    "DEFAULT",
    "DIV",
    "DO",
    "ELSE",
    "ELSEIF",
    "ENDFOR",
    "ENDFUNC",
    "ENDIF",
    "ENDMODULE",
    "ENDPROC",
    "ENDRECORD",
    "ENDTEST",
    "ENDTRAP",
    "ENDWHILE",
    "ERROR",
    "EXIT",
    "FALSE",
    "FOR",
    "FROM",
    "FUNC",
    "GOTO",
    "IF",
    "INOUT",
    "LOCAL",
    "MOD",
    "MODULE",
    "NOSTEPIN",
    "NOT",
    "NOVIEW",
    "OR",
    "PERS",
    "PROC",
    "RAISE",
    "READONLY",
    "RECORD",
    "RETRY",
    "RETURN",
    "STEP",
    "SYSMODULE",
    "TEST",
    "THEN",
    "TO",
    "TRAP",
    "TRUE",
    "TRYNEXT",
    "UNDO",
    "VAR",
    "VIEWONLY",
    "WHILE",
    "WITH",
    "XOR",
    "TASK",
];

/// A valid RAPID identifier; the only way a name reaches a written module.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RapidName(String);

impl RapidName {
    /// `s` if it is a valid identifier, else why not.
    pub fn new(s: &str) -> Result<RapidName, String> {
        let mut chars = s.chars();
        let first_ok = chars.next().is_some_and(|c| c.is_ascii_alphabetic());
        if !first_ok || !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(format!(
                "{s:?} is not a RAPID name (a letter, then letters, digits and _)"
            ));
        }
        if s.len() > MAX_LEN {
            return Err(format!("{s:?} is longer than RAPID's {MAX_LEN} characters"));
        }
        if is_reserved(s) {
            return Err(format!("{s:?} is a reserved word of RAPID"));
        }
        Ok(RapidName(s.to_string()))
    }

    /// A valid identifier made from any text, deterministically: every character that may
    /// not appear becomes `_`, a name that does not start with a letter gets `t_` before
    /// it, a reserved word gets `_` after it, and the result is cut to [`MAX_LEN`].
    pub fn sanitised(raw: &str) -> RapidName {
        let mut s: String = raw
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        if !s.starts_with(|c: char| c.is_ascii_alphabetic()) {
            s.insert_str(0, "t_");
        }
        s.truncate(MAX_LEN);
        if is_reserved(&s) {
            s.push('_');
        }
        RapidName(s)
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The key RAPID compares by.
    fn folded(&self) -> String {
        self.0.to_ascii_uppercase()
    }
}

impl std::fmt::Display for RapidName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

fn is_reserved(s: &str) -> bool {
    RESERVED.iter().any(|r| r.eq_ignore_ascii_case(s))
}

/// Identifiers for `raws`, in order, unique without regard to case: each is
/// [`RapidName::sanitised`]; one that clashes with an earlier one gets `_2`, `_3`, ... (its
/// stem cut to keep within [`MAX_LEN`]). Valid, distinct names come through unchanged.
pub fn unique_names<S: AsRef<str>>(raws: &[S]) -> Vec<RapidName> {
    let mut taken: HashSet<String> = HashSet::new();
    let mut out = Vec::with_capacity(raws.len());
    for raw in raws {
        let base = RapidName::sanitised(raw.as_ref());
        let mut name = base.clone();
        let mut k = 2usize;
        while !taken.insert(name.folded()) {
            let suffix = format!("_{k}");
            let mut stem = base.0.clone();
            stem.truncate(MAX_LEN - suffix.len());
            name = RapidName(stem + &suffix);
            k += 1;
        }
        out.push(name);
    }
    out
}

/// `text` as the body of a one-line comment: printable ASCII only (anything else, line
/// breaks included, becomes `?`).
pub fn comment_text(text: &str) -> String {
    text.chars()
        .map(|c| if (' '..='~').contains(&c) { c } else { '?' })
        .collect()
}

/// The text of a RAPID file: UTF-8 when it is, else ISO 8859-1 (what RobotStudio and the
/// controller write), in which every byte is the character of the same number.
pub fn decode_text(bytes: Vec<u8>) -> String {
    String::from_utf8(bytes)
        .unwrap_or_else(|e| e.into_bytes().iter().map(|&b| char::from(b)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valid_names_pass_and_others_say_why() {
        assert_eq!(RapidName::new("p_2").unwrap().as_str(), "p_2");
        for bad in [
            "",
            "2p",
            "p 2",
            "_p",
            "päd",
            "PROC",
            "endmodule",
            &"a".repeat(33),
        ] {
            assert!(RapidName::new(bad).is_err(), "{bad:?}");
        }
        assert!(RapidName::new(&"a".repeat(32)).is_ok());
    }

    #[test]
    fn any_text_becomes_a_valid_name_deterministically() {
        let hostile = "x:=[[0,0,0,0,0,0],[9E9]];\n  PROC main()\n  ENDPROC";
        let n = RapidName::sanitised(hostile);
        assert!(RapidName::new(n.as_str()).is_ok(), "{n}");
        assert_eq!(n, RapidName::sanitised(hostile));
        assert_eq!(RapidName::sanitised("p 2").as_str(), "p_2");
        assert_eq!(RapidName::sanitised("2nd").as_str(), "t_2nd");
        assert_eq!(RapidName::sanitised("").as_str(), "t_");
        assert_eq!(RapidName::sanitised("Proc").as_str(), "Proc_");
        assert_eq!(RapidName::sanitised("Grüße").as_str(), "Gr__e");
    }

    #[test]
    fn names_are_made_unique_without_regard_to_case() {
        let long = "a".repeat(40);
        let names = unique_names(&["home", "Home", "p 2", "p_2", long.as_str(), long.as_str()]);
        let s: Vec<&str> = names.iter().map(RapidName::as_str).collect();
        assert_eq!(s[..4], ["home", "Home_2", "p_2", "p_2_2"]);
        assert_eq!(s[4].len(), 32);
        assert_eq!(s[5], format!("{}_2", "a".repeat(30)));
        let folded: HashSet<String> = names.iter().map(RapidName::folded).collect();
        assert_eq!(folded.len(), names.len());
    }

    #[test]
    fn comments_hold_one_line_of_printable_ascii() {
        assert_eq!(
            comment_text("Cell A\n  PROC main()\r\u{7}é"),
            "Cell A?  PROC main()???"
        );
        let latin1 = b"! Greifer \xf6ffnen".to_vec();
        assert_eq!(decode_text(latin1), "! Greifer öffnen");
        assert_eq!(decode_text("ö".as_bytes().to_vec()), "ö");
    }
}
