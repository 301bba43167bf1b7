//! ABB RAPID joint targets.
//!
//! A `jointtarget` is `[[rax_1, ..., rax_6], [eax_a, ..., eax_f]]`: the robot axes in
//! degrees, then six external axes (9E9 where there is none). RAPID is case-insensitive,
//! `!` starts a comment that runs to the end of the line, and a declaration ends with `;`
//! and may span lines. This module reads the `CONST`, `PERS` and `VAR` jointtarget
//! declarations of a module (other statements are skipped) and writes modules of them.

use std::fmt::Write as _;

/// The value RAPID uses for an axis that does not exist.
pub const NO_AXIS: f64 = 9e9;

/// One declared joint target.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTarget {
    pub name: String,
    /// Robot axes, degrees.
    pub joints_deg: Vec<f64>,
    /// External axes as written (9E9: none).
    pub external: Vec<f64>,
    /// Line of the declaration in its file (1-based; 0 for targets not read from a file).
    pub line: usize,
}

/// A RAPID text that does not parse: the message names the file and line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{origin}:{line}: {message}")]
pub struct RapidError {
    pub origin: String,
    pub line: usize,
    pub message: String,
}

/// A statement: its text (comments removed, newlines as spaces), the line of each of its
/// characters, and whether it ended with `;`.
struct Statement {
    text: String,
    lines: Vec<usize>,
    terminated: bool,
}

/// The statements of `text`, split at every `;` outside string literals (so a `!` or `;`
/// inside one does not cut a statement); a last one without its `;` is returned too,
/// marked unterminated. Statements without a `;` of their own (`MODULE m`, `PROC p()`)
/// stay glued to the next one: [`declaration`] finds its keywords wherever they start.
fn statements(text: &str) -> Vec<Statement> {
    let mut out = Vec::new();
    let empty = || Statement {
        text: String::new(),
        lines: Vec::new(),
        terminated: false,
    };
    let mut current = empty();
    let (mut line, mut in_string) = (1, false);
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        let push = |s: &mut Statement, c: char| {
            s.text.push(c);
            s.lines.resize(s.text.len(), line);
        };
        match c {
            '\n' => {
                push(&mut current, ' ');
                line += 1;
            }
            '"' => {
                in_string = !in_string;
                push(&mut current, c);
            }
            '!' if !in_string => {
                while chars.peek().is_some_and(|&n| n != '\n') {
                    chars.next();
                }
            }
            ';' if !in_string => {
                current.terminated = true;
                out.push(std::mem::replace(&mut current, empty()));
            }
            _ => push(&mut current, c),
        }
    }
    if !current.text.trim().is_empty() {
        out.push(current);
    }
    out
}

/// `[a, b, ...]` as numbers, or why not.
fn number_list(s: &str) -> Result<Vec<f64>, String> {
    let inner = s
        .trim()
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .ok_or_else(|| format!("expected [...], found {s:?}"))?;
    inner
        .split(',')
        .map(|v| {
            let v = v.trim();
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{v:?} is not a number"))
        })
        .collect()
}

/// The two lists of a jointtarget value `[[...],[...]]`.
fn target_value(value: &str) -> Result<(Vec<f64>, Vec<f64>), String> {
    let v = value.trim();
    let inner = v
        .strip_prefix('[')
        .and_then(|r| r.strip_suffix(']'))
        .ok_or_else(|| format!("a jointtarget is [[robax],[extax]], found {v:?}"))?;
    let split = inner
        .find(']')
        .ok_or_else(|| format!("a jointtarget is [[robax],[extax]], found {v:?}"))?;
    let (robax, rest) = inner.split_at(split + 1);
    let extax = rest
        .trim()
        .strip_prefix(',')
        .ok_or_else(|| format!("a jointtarget is [[robax],[extax]], found {v:?}"))?;
    Ok((number_list(robax)?, number_list(extax)?))
}

/// Where in `statement` a jointtarget declaration starts (at its `LOCAL`/`TASK`, or its
/// `CONST`/`PERS`/`VAR`), if it holds one.
fn declaration_start(statement: &str) -> Option<usize> {
    let words: Vec<(usize, &str)> = statement
        .split_whitespace()
        .map(|w| (w.as_ptr() as usize - statement.as_ptr() as usize, w))
        .collect();
    let storage = |w: &str| {
        ["CONST", "PERS", "VAR"]
            .iter()
            .any(|k| w.eq_ignore_ascii_case(k))
    };
    let k = words
        .windows(2)
        .position(|p| storage(p[0].1) && p[1].1.eq_ignore_ascii_case("jointtarget"))?;
    let scoped = k > 0
        && ["LOCAL", "TASK"]
            .iter()
            .any(|s| words[k - 1].1.eq_ignore_ascii_case(s));
    Some(words[if scoped { k - 1 } else { k }].0)
}

/// The name and value of the jointtarget declaration `decl` (from its keywords on).
fn declaration(decl: &str) -> Result<(String, String), String> {
    let after = decl
        .to_ascii_lowercase()
        .find("jointtarget")
        .map_or(decl, |k| &decl[k + "jointtarget".len()..]);
    match after.split_once(":=") {
        Some((name, value)) => Ok((name.trim().to_string(), value.trim().to_string())),
        None => Err(format!("jointtarget {} has no value (:=)", after.trim())),
    }
}

/// Every jointtarget declaration of the RAPID module `text`, in order. `origin` names the
/// file in errors; a module without any is an error too.
pub fn parse_joint_targets(text: &str, origin: &str) -> Result<Vec<JointTarget>, RapidError> {
    let mut out = Vec::new();
    for st in statements(text) {
        let Some(at) = declaration_start(&st.text) else {
            continue;
        };
        let line = st.lines[at];
        let err = |message: String| RapidError {
            origin: origin.to_string(),
            line,
            message,
        };
        let (name, value) = declaration(&st.text[at..]).map_err(err)?;
        if !st.terminated {
            return Err(err(format!("jointtarget {name} does not end with ;")));
        }
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(err(format!("{name:?} is not a RAPID name")));
        }
        let (joints_deg, external) =
            target_value(&value).map_err(|m| err(format!("{name}: {m}")))?;
        out.push(JointTarget {
            name,
            joints_deg,
            external,
            line,
        });
    }
    if out.is_empty() {
        return Err(RapidError {
            origin: origin.to_string(),
            line: 0,
            message: "no jointtarget declarations".into(),
        });
    }
    Ok(out)
}

/// A number as RAPID reads it back: 9E9 for a missing axis, otherwise fixed point with
/// six decimals (a micro-degree; RAPID's `num` holds about seven significant digits).
fn rapid_number(v: f64) -> String {
    if v >= NO_AXIS {
        return "9E+09".to_string();
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

fn rapid_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|&v| rapid_number(v)).collect();
    format!("[{}]", items.join(","))
}

/// One `CONST jointtarget` declaration line (six external axes of 9E9 where the target has
/// none).
pub fn declaration_line(t: &JointTarget) -> String {
    let mut ext = t.external.clone();
    ext.resize(6, NO_AXIS);
    format!(
        "CONST jointtarget {}:=[{},{}];",
        t.name,
        rapid_list(&t.joints_deg),
        rapid_list(&ext)
    )
}

/// A routine of a module: its name, and how it moves to each target in turn.
#[derive(Debug, Clone, PartialEq)]
pub struct Visit {
    pub routine: String,
    /// Speed data, e.g. `v200`.
    pub speed: String,
    /// Zone data, e.g. `fine`.
    pub zone: String,
    /// Tool data, e.g. `tool0`.
    pub tool: String,
}

/// A RAPID module named `name` with a comment header (one `!` line per entry), the
/// targets as `CONST jointtarget` declarations and, if `visit` is given, a routine that
/// moves to each of them with `MoveAbsJ`.
pub fn module(
    name: &str,
    header: &[String],
    targets: &[JointTarget],
    visit: Option<&Visit>,
) -> String {
    let mut out = format!("MODULE {name}\n");
    for h in header {
        let _ = writeln!(out, "  ! {h}");
    }
    for t in targets {
        let _ = writeln!(out, "  {}", declaration_line(t));
    }
    if let Some(v) = visit {
        let _ = writeln!(out, "\n  PROC {}()", v.routine);
        for t in targets {
            let _ = writeln!(
                out,
                "    MoveAbsJ {}\\NoEOffs, {}, {}, {};",
                t.name, v.speed, v.zone, v.tool
            );
        }
        out.push_str("  ENDPROC\n");
    }
    out.push_str("ENDMODULE\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "MODULE Cell\n\
        ! targets taught on the pendant; ignore: CONST jointtarget fake:=[[1],[2]];\n\
        CONST jointtarget home:=[[0,0,0,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\n\
        LOCAL CONST jointtarget p_2 := [ [ 10.5, -20, 30.25, 0, 45, -90 ],\n\
                                      [ 9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09 ] ];\n\
        PERS tooldata gripper:=[TRUE,[[0,0,100],[1,0,0,0]],[1,[0,0,50],[1,0,0,0],0,0,0]];\n\
        pers JointTarget lower:=[[1,2,3,4,5,6],[9E9,9E9,9E9,9E9,9E9,9E9]];\n\
        PROC main()\n  MoveAbsJ home\\NoEOffs, v100, fine, tool0;\nENDPROC\nENDMODULE\n";

    #[test]
    fn reads_every_jointtarget_declaration_and_skips_the_rest() {
        let t = parse_joint_targets(SAMPLE, "cell.mod").unwrap();
        let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["home", "p_2", "lower"]);
        assert_eq!(t[1].joints_deg, [10.5, -20.0, 30.25, 0.0, 45.0, -90.0]);
        assert_eq!(t[1].external, [9e9; 6]);
        assert_eq!((t[0].line, t[1].line, t[2].line), (3, 4, 7));
    }

    #[test]
    fn a_written_module_reads_back_into_the_same_targets() {
        let targets: Vec<JointTarget> = (0..5)
            .map(|k| JointTarget {
                name: format!("cal_{k:04}"),
                joints_deg: vec![
                    k as f64 * 10.123456,
                    -33.5,
                    0.000001,
                    179.999999,
                    -0.25,
                    400.0,
                ],
                external: Vec::new(),
                line: 0,
            })
            .collect();
        let visit = Visit {
            routine: "VisitAll".into(),
            speed: "v200".into(),
            zone: "fine".into(),
            tool: "tool0".into(),
        };
        let text = module("CalibPlan", &["5 poses".into()], &targets, Some(&visit));
        assert!(text.contains("MoveAbsJ cal_0003\\NoEOffs, v200, fine, tool0;"));
        let back = parse_joint_targets(&text, "plan.mod").unwrap();
        assert_eq!(back.len(), 5);
        for (a, b) in targets.iter().zip(&back) {
            assert_eq!(a.name, b.name);
            for (x, y) in a.joints_deg.iter().zip(&b.joints_deg) {
                assert!((x - y).abs() <= 5e-7, "{x} vs {y}");
            }
            assert_eq!(b.external, [NO_AXIS; 6]);
        }
    }

    #[test]
    fn malformed_declarations_name_the_line() {
        let e = parse_joint_targets(
            "MODULE m\n\nCONST jointtarget a:=[[1,2,x],[9E9]];\nENDMODULE",
            "m.mod",
        )
        .unwrap_err();
        assert_eq!(e.line, 3);
        assert!(e.to_string().starts_with("m.mod:3: a: "), "{e}");
        let e = parse_joint_targets("CONST jointtarget b;", "m.mod").unwrap_err();
        assert!(e.message.contains("no value"), "{e}");
        let e = parse_joint_targets("MODULE m\nENDMODULE", "m.mod").unwrap_err();
        assert!(e.message.contains("no jointtarget"), "{e}");
        let e = parse_joint_targets("CONST jointtarget c:=[[1,2],[3]]", "m.mod").unwrap_err();
        assert!(e.message.contains("does not end with ;"), "{e}");
        let e = parse_joint_targets("CONST jointtarget d:=[[1,inf],[3]];", "m.mod").unwrap_err();
        assert!(e.message.contains("not a number"), "{e}");
    }

    #[test]
    fn numbers_are_written_so_rapid_reads_them() {
        assert_eq!(rapid_number(9e9), "9E+09");
        assert_eq!(rapid_number(-0.0000001), "0");
        assert_eq!(rapid_number(12.5), "12.5");
        assert_eq!(rapid_number(-90.0), "-90");
    }
}
