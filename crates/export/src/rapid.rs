//! ABB RAPID joint targets.
//!
//! A `jointtarget` is `[[rax_1, ..., rax_6], [eax_a, ..., eax_f]]`: the robot axes in
//! degrees, then six external axes (9E9 where there is none). RAPID is case-insensitive,
//! `!` starts a comment that runs to the end of the line, and a declaration ends with `;`
//! and may span lines. This module reads the `CONST`, `PERS` and `VAR` jointtarget
//! declarations of a module (other statements, and declarations without a value such as
//! `VAR jointtarget j;`, are skipped) and writes modules of them.
//!
//! A written module holds numbers, identifiers ([`RapidName`]) and one-line comments
//! ([`comment_text`]) only. A robot with other than six axes keeps six robot axes in
//! every target: fewer are padded with 9E9, a seventh and further axes are the first
//! external axes (as on a 7-axis arm, whose arm angle is `eax_a`).

pub use crate::rapid_name::{RapidName, comment_text, decode_text, unique_names};
use std::fmt::Write as _;

/// The value RAPID uses for an axis that does not exist.
pub const NO_AXIS: f64 = 9e9;

/// A jointtarget has six robot axes and six external axes.
pub const AXES: usize = 6;

/// One declared joint target.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTarget {
    pub name: RapidName,
    /// The robot's axes, degrees: the six robot axes as read (see [`robot_axes`] for a
    /// robot of another count) or, to write, as many as the robot has.
    pub joints_deg: Vec<f64>,
    /// External axes as written (9E9: none), after those the robot's own axes take.
    pub external: Vec<f64>,
    /// Line of the declaration in its file (1-based; 0 for targets not read from a file).
    pub line: usize,
    /// A comment written on the line before the declaration.
    pub note: Option<String>,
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

/// The name and value of the jointtarget declaration `decl` (from its keywords on); no
/// value (`VAR jointtarget j;`, given one at run time) is `Ok(None)`.
fn declaration(decl: &str) -> Result<Option<(String, String)>, String> {
    let after = decl
        .to_ascii_lowercase()
        .find("jointtarget")
        .map_or(decl, |k| &decl[k + "jointtarget".len()..]);
    match after.split_once(":=") {
        Some((name, value)) => Ok(Some((name.trim().to_string(), value.trim().to_string()))),
        None if RapidName::new(after.trim()).is_ok() => Ok(None),
        None => Err(format!("jointtarget {} has no value (:=)", after.trim())),
    }
}

/// The identifier of a declaration, or why it is not one.
fn declared_name(name: &str) -> Result<RapidName, String> {
    if name.contains('{') {
        return Err(format!(
            "{name}: arrays of jointtargets are not read; declare each target on its own"
        ));
    }
    RapidName::new(name)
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
        let Some((name, value)) = declaration(&st.text[at..]).map_err(err)? else {
            continue;
        };
        if !st.terminated {
            return Err(err(format!("jointtarget {name} does not end with ;")));
        }
        let name = declared_name(&name).map_err(err)?;
        let (joints_deg, external) =
            target_value(&value).map_err(|m| err(format!("{name}: {m}")))?;
        out.push(JointTarget {
            name,
            joints_deg,
            external,
            line,
            note: None,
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

/// A target as read, for a robot of `joints` axes: its first `joints` robot axes (the
/// others must be 9E9), or for more than six the six and the first external axes, which
/// leave `external`. Errors say what does not fit.
pub fn robot_axes(t: &JointTarget, joints: usize) -> Result<JointTarget, String> {
    let (robax, extax) = (&t.joints_deg, &t.external);
    if robax.len() != AXES || extax.len() != AXES {
        return Err(format!(
            "{} has {} robot and {} external axes, RAPID has {AXES} and {AXES}",
            t.name,
            robax.len(),
            extax.len()
        ));
    }
    let mut all = robax.clone();
    all.extend_from_slice(extax);
    if joints > all.len() {
        return Err(format!("{}: a robot of {joints} axes", t.name));
    }
    if joints < AXES && robax[joints..].iter().any(|&v| v < NO_AXIS) {
        return Err(format!(
            "{} sets robot axes beyond the robot's {joints}",
            t.name
        ));
    }
    let external = all.split_off(joints.max(AXES));
    all.truncate(joints);
    Ok(JointTarget {
        joints_deg: all,
        external,
        ..t.clone()
    })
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

/// One `CONST jointtarget` declaration line: six robot axes (9E9 beyond the robot's),
/// then the robot's axes beyond six and the target's external axes, to six (9E9). More
/// axes than twelve cannot be written.
pub fn declaration_line(t: &JointTarget) -> Result<String, String> {
    let joints = &t.joints_deg;
    let mut robax: Vec<f64> = joints.iter().copied().take(AXES).collect();
    robax.resize(AXES, NO_AXIS);
    let mut extax: Vec<f64> = joints.iter().copied().skip(AXES).collect();
    extax.extend_from_slice(&t.external);
    if extax.len() > AXES {
        return Err(format!(
            "{}: {} axes do not fit a jointtarget's {AXES} robot and {AXES} external axes",
            t.name,
            joints.len() + t.external.len()
        ));
    }
    extax.resize(AXES, NO_AXIS);
    Ok(format!(
        "CONST jointtarget {}:=[{},{}];",
        t.name,
        rapid_list(&robax),
        rapid_list(&extax)
    ))
}

/// A routine of a module: its name, and how it moves to each target in turn.
#[derive(Debug, Clone, PartialEq)]
pub struct Visit {
    pub routine: RapidName,
    /// Speed data, e.g. `v200`.
    pub speed: RapidName,
    /// Zone data, e.g. `fine`.
    pub zone: RapidName,
    /// Tool data, e.g. `tool0`.
    pub tool: RapidName,
}

/// A RAPID module named `name` with a comment header (one `!` line per entry, see
/// [`comment_text`]), the targets as `CONST jointtarget` declarations (each after its note
/// as a comment) and, if `visit` is given, a routine that moves to each of them with
/// `MoveAbsJ`. Target names must be unique without regard to case ([`unique_names`]).
pub fn module(
    name: &RapidName,
    header: &[String],
    targets: &[JointTarget],
    visit: Option<&Visit>,
) -> Result<String, String> {
    let mut seen = std::collections::HashSet::new();
    if let Some(t) = targets
        .iter()
        .find(|t| !seen.insert(t.name.as_str().to_ascii_uppercase()))
    {
        return Err(format!("the target name {} is used twice", t.name));
    }
    let mut out = format!("MODULE {name}\n");
    for h in header {
        let _ = writeln!(out, "  ! {}", comment_text(h));
    }
    for t in targets {
        if let Some(n) = &t.note {
            let _ = writeln!(out, "  ! {}", comment_text(n));
        }
        let _ = writeln!(out, "  {}", declaration_line(t)?);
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
    Ok(out)
}

/// Whether `text` is a module of the form [`module`] writes, line by line: `MODULE id`,
/// comments of printable ASCII, `CONST jointtarget id:=[[6 numbers],[6 numbers]];` with
/// identifiers unique without regard to case, at most one `PROC id()` of `MoveAbsJ`
/// moves to declared targets, `ENDPROC`, `ENDMODULE`. The grammar the tests and the fuzz
/// target hold every written module to; the first line that does not fit is the error.
pub fn check_module(text: &str) -> Result<(), String> {
    let mut declared = std::collections::HashSet::new();
    let (mut procs, mut in_proc, mut ended) = (0, false, false);
    let lines: Vec<&str> = text.lines().collect();
    let fail = |k: usize, why: &str| Err(format!("line {}: {why}: {:?}", k + 1, lines[k]));
    for (k, raw) in lines.iter().enumerate() {
        let l = raw.trim();
        let ok = match () {
            _ if ended => false,
            _ if k == 0 => l.strip_prefix("MODULE ").is_some_and(is_id),
            _ if l.is_empty() => true,
            _ if l.starts_with('!') => l.chars().all(|c| (' '..='~').contains(&c)),
            _ if l == "ENDMODULE" => {
                ended = !in_proc;
                ended
            }
            _ if l == "ENDPROC" => std::mem::replace(&mut in_proc, false),
            _ if l.starts_with("PROC ") => {
                procs += 1;
                in_proc = procs == 1 && l[5..].strip_suffix("()").is_some_and(is_id);
                in_proc
            }
            _ if in_proc => is_move(l, &declared),
            _ => declared_target(l).is_some_and(|n| declared.insert(n.to_ascii_uppercase())),
        };
        if !ok {
            return fail(k, "not of the written form");
        }
    }
    match ended {
        true => Ok(()),
        false => Err("no ENDMODULE at the end".into()),
    }
}

fn is_id(s: &str) -> bool {
    RapidName::new(s).is_ok()
}

/// The name a `CONST jointtarget` line of the written form declares.
fn declared_target(l: &str) -> Option<&str> {
    let rest = l.strip_prefix("CONST jointtarget ")?;
    let (name, value) = rest.split_once(":=")?;
    let value = value.strip_suffix(';')?;
    let (robax, extax) = target_value(value).ok()?;
    (is_id(name) && robax.len() == AXES && extax.len() == AXES).then_some(name)
}

/// A `MoveAbsJ target\NoEOffs, speed, zone, tool;` line to a declared target.
fn is_move(l: &str, declared: &std::collections::HashSet<String>) -> bool {
    let Some(rest) = l
        .strip_prefix("MoveAbsJ ")
        .and_then(|r| r.strip_suffix(';'))
    else {
        return false;
    };
    let Some((target, args)) = rest.split_once("\\NoEOffs, ") else {
        return false;
    };
    let args: Vec<&str> = args.split(", ").collect();
    declared.contains(&target.to_ascii_uppercase())
        && args.len() == 3
        && args.iter().all(|a| is_id(a))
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
        VAR jointtarget now;\n\
        PROC main()\n  now := CJointT();\n  MoveAbsJ home\\NoEOffs, v100, fine, tool0;\nENDPROC\nENDMODULE\n";

    #[test]
    fn reads_every_jointtarget_declaration_and_skips_the_rest() {
        let t = parse_joint_targets(SAMPLE, "cell.mod").unwrap();
        let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
        // (the declaration without a value is skipped)
        assert_eq!(names, ["home", "p_2", "lower"]);
        assert_eq!(t[1].joints_deg, [10.5, -20.0, 30.25, 0.0, 45.0, -90.0]);
        assert_eq!(t[1].external, [9e9; 6]);
        assert_eq!((t[0].line, t[1].line, t[2].line), (3, 4, 7));
    }

    #[test]
    fn a_written_module_reads_back_into_the_same_targets() {
        let targets: Vec<JointTarget> = (0..5)
            .map(|k| JointTarget {
                name: RapidName::new(&format!("cal_{k:04}")).unwrap(),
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
                note: None,
            })
            .collect();
        let id = |s: &str| RapidName::new(s).unwrap();
        let visit = Visit {
            routine: id("VisitAll"),
            speed: id("v200"),
            zone: id("fine"),
            tool: id("tool0"),
        };
        let text = module(
            &id("CalibPlan"),
            &["5 poses".into()],
            &targets,
            Some(&visit),
        )
        .unwrap();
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
        let e = parse_joint_targets("CONST jointtarget b c;", "m.mod").unwrap_err();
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

    /// Deterministic hostile names: fragments of RAPID, quotes, line breaks, control and
    /// non-ASCII characters, case twins and reserved words, glued by a small LCG.
    fn hostile_names(n: usize, seed: u64) -> Vec<String> {
        const PARTS: [&str; 16] = [
            "home",
            "Home",
            "p 2",
            "x:=[[0,0,0,0,0,0],[9E9]];",
            "\n  PROC main()\n",
            "ENDPROC",
            "\"",
            "!",
            ";",
            "\r",
            "\u{7}",
            "é",
            "PROC",
            "_",
            "9",
            "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa",
        ];
        let mut x = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 33) as usize
        };
        (0..n)
            .map(|_| {
                (0..1 + next() % 3)
                    .map(|_| PARTS[next() % PARTS.len()])
                    .collect()
            })
            .collect()
    }

    #[test]
    fn hostile_names_give_a_module_of_the_written_form_that_reads_back() {
        for seed in 0..50 {
            let raw = hostile_names(12, seed);
            let names = unique_names(&raw);
            let targets: Vec<JointTarget> = names
                .iter()
                .enumerate()
                .map(|(k, name)| JointTarget {
                    name: name.clone(),
                    joints_deg: vec![k as f64 * 1.5, -2.25, 3.0, 0.5, 45.0, -90.0],
                    external: Vec::new(),
                    line: 0,
                    note: raw.get(k).cloned(),
                })
                .collect();
            let id = RapidName::sanitised;
            let header = raw.clone();
            let visit = Visit {
                routine: id(&raw[0]),
                speed: id("v200"),
                zone: id("fine"),
                tool: id("tool0"),
            };
            let text = module(&id(&raw[1]), &header, &targets, Some(&visit)).unwrap();
            check_module(&text).unwrap_or_else(|e| panic!("seed {seed}: {e}\n{text}"));
            let back = parse_joint_targets(&text, "m.mod").unwrap();
            assert_eq!(back.len(), targets.len(), "seed {seed}");
            for (a, b) in targets.iter().zip(&back) {
                assert_eq!(a.name, b.name);
                assert_eq!(a.joints_deg, b.joints_deg);
            }
        }
    }

    #[test]
    fn the_written_form_refuses_what_the_writer_never_writes() {
        let good = "MODULE m\n  ! ok\n  CONST jointtarget a:=[[1,2,3,4,5,6],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]];\n\n  PROC go()\n    MoveAbsJ a\\NoEOffs, v200, fine, tool0;\n  ENDPROC\nENDMODULE\n";
        check_module(good).unwrap();
        for bad in [
            good.replace("a:=", "A2 b:="),
            good.replace("MoveAbsJ a", "MoveAbsJ b"),
            good.replace("! ok", "! ok\n  PROC main()"),
            good.replace("[[1,2,3,4,5,6]", "[[1,2,3,4,5]"),
            good.replace("ENDMODULE\n", ""),
            good.replace("  ! ok\n", "  ! ok\n  CONST jointtarget A:=[[1,2,3,4,5,6],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]];\n"),
        ] {
            assert!(check_module(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn robots_of_other_axis_counts_keep_six_robot_axes() {
        for joints in [4usize, 6, 7] {
            let q: Vec<f64> = (0..joints).map(|k| 10.0 * k as f64 + 1.0).collect();
            let t = JointTarget {
                name: RapidName::new("t1").unwrap(),
                joints_deg: q.clone(),
                external: Vec::new(),
                line: 0,
                note: None,
            };
            let line = declaration_line(&t).unwrap();
            let read = parse_joint_targets(&line, "m.mod").unwrap();
            assert_eq!(read[0].joints_deg.len(), AXES, "{line}");
            let back = robot_axes(&read[0], joints).unwrap();
            assert_eq!(back.joints_deg, q, "{line}");
            assert_eq!(back.external.len(), AXES - joints.saturating_sub(AXES));
        }
        let thirteen = JointTarget {
            name: RapidName::new("t").unwrap(),
            joints_deg: vec![0.0; 13],
            external: Vec::new(),
            line: 0,
            note: None,
        };
        assert!(declaration_line(&thirteen).is_err());
    }

    #[test]
    fn modules_as_robotstudio_writes_them_are_read() {
        let latin1 = b"MODULE M\n! Greifer \xf6ffnen\nVAR jointtarget j;\nLOCAL PERS jointtarget p:=[[1,2,3,4,5,6],[9E9,9E9,9E9,9E9,9E9,9E9]];\nTASK CONST jointtarget q:=[[1,2,3,4,5,6],[9E9,9E9,9E9,9E9,9E9,9E9]];\nENDMODULE\n".to_vec();
        let t = parse_joint_targets(&decode_text(latin1), "M.mod").unwrap();
        let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["p", "q"]);
        let e = parse_joint_targets(
            "CONST jointtarget path{2}:=[[[1,2,3,4,5,6],[9E9,9E9,9E9,9E9,9E9,9E9]]];",
            "m",
        )
        .unwrap_err();
        assert!(e.message.contains("arrays of jointtargets"), "{e}");
    }
}
