//! The parsing of RWS JSON bodies (1.0's `?json=1` and 2.0's HAL JSON), RAPID literals and
//! form encoding; pure. Paths per version are in `version`.

use serde_json::Value;

/// Ends the session and frees its slot.
pub const LOGOUT: &str = "/logout";

/// Errors in a response body.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    #[error("response is not JSON: {0}")]
    NotJson(String),
    #[error("response has no state object of type {0}")]
    NoState(String),
    #[error("field {0} missing or not a number")]
    Field(String),
}

/// The first `_embedded._state` object (RWS 1.0) or `state` object (RWS 2.0) of `type_`.
pub fn state_object(body: &str, type_: &str) -> Result<serde_json::Map<String, Value>, ParseError> {
    let v: Value = serde_json::from_str(body).map_err(|e| ParseError::NotJson(e.to_string()))?;
    let list = v
        .pointer("/_embedded/_state")
        .or_else(|| v.get("state"))
        .and_then(Value::as_array)
        .ok_or_else(|| ParseError::NoState(type_.into()))?;
    list.iter()
        .filter_map(Value::as_object)
        .find(|o| o.get("_type").and_then(Value::as_str) == Some(type_))
        .cloned()
        .ok_or_else(|| ParseError::NoState(type_.into()))
}

fn string_field(o: &serde_json::Map<String, Value>, key: &str) -> Result<String, ParseError> {
    o.get(key)
        .and_then(Value::as_str)
        .map(str::to_string)
        .ok_or_else(|| ParseError::Field(key.into()))
}

/// The robot axes of a `jointtarget` (`rax_1` … `rax_6`).
pub const ROBOT_AXES: usize = 6;

/// Its external axes (`eax_a` … `eax_f`): where a 7-axis arm's seventh axis, a track or a
/// positioner are.
pub const EXTERNAL_AXES: usize = 6;

/// The value RAPID writes for an external axis that is not in use.
const UNUSED: &str = "9E9";

/// Whether an external axis value means "not in use" (9E9, which a controller may send
/// back rounded through single precision as 8999999488).
fn unused(v: f64) -> bool {
    v.abs() >= 1e9
}

/// The axes of a joint target, degrees (mm for linear external axes): the six robot axes
/// (`rax_1` … `rax_6`), then every external axis in use (`eax_a` …, up to the first one
/// that is not), all sent as strings.
pub fn joint_target(body: &str) -> Result<Vec<f64>, ParseError> {
    let o = state_object(body, "ms-jointtarget")?;
    let number = |key: String| -> Result<f64, ParseError> {
        let v: f64 = string_field(&o, &key)?
            .trim()
            .parse()
            .map_err(|_| ParseError::Field(key.clone()))?;
        v.is_finite().then_some(v).ok_or(ParseError::Field(key))
    };
    let mut q = (1..=ROBOT_AXES)
        .map(|k| number(format!("rax_{k}")))
        .collect::<Result<Vec<_>, _>>()?;
    for e in "abcdef".chars() {
        let key = format!("eax_{e}");
        if !o.contains_key(&key) {
            break;
        }
        match number(key)? {
            v if unused(v) => break,
            v => q.push(v),
        }
    }
    Ok(q)
}

/// RAPID execution state (`running` / `stopped`).
pub fn execution_state(body: &str) -> Result<String, ParseError> {
    string_field(&state_object(body, "rap-execution")?, "ctrlexecstate")
}

/// Controller state (`motoron`, `motoroff`, …).
pub fn ctrl_state(body: &str) -> Result<String, ParseError> {
    string_field(&state_object(body, "pnl-ctrlstate")?, "ctrlstate")
}

/// Value of a RAPID variable, as a RAPID literal.
pub fn symbol_value(body: &str) -> Result<String, ParseError> {
    string_field(&state_object(body, "rap-data")?, "value")
}

/// An arm's axes that a `jointtarget` cannot hold: it has six robot and six external axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a jointtarget holds 6 robot axes and 6 external ones, not {axes} axes")]
pub struct TooManyAxes {
    pub axes: usize,
}

/// A RAPID `jointtarget` literal of an arm's axes: the first six are the robot's, a
/// seventh and more the external axes `eax_a`, ... in order; every slot left is 9E9
/// (unused).
pub fn jointtarget_literal(q: &[f64]) -> Result<String, TooManyAxes> {
    if q.len() > ROBOT_AXES + EXTERNAL_AXES {
        return Err(TooManyAxes { axes: q.len() });
    }
    let slot = |k: usize| q.get(k).map_or(UNUSED.to_string(), |v| format!("{v:.6}"));
    let robot: Vec<String> = (0..ROBOT_AXES).map(slot).collect();
    let external: Vec<String> = (ROBOT_AXES..ROBOT_AXES + EXTERNAL_AXES).map(slot).collect();
    Ok(format!("[[{}],[{}]]", robot.join(","), external.join(",")))
}

/// The axes of a RAPID `jointtarget` literal (`[[j1,...,j6],[e1,...,e6]]`): the six robot
/// axes, then the external axes in use up to the first unused one (9E9).
pub fn parse_jointtarget_literal(s: &str) -> Option<Vec<f64>> {
    let inner = s.trim().strip_prefix("[[")?;
    let (robot, rest) = inner.split_once(']')?;
    let numbers = |list: &str| -> Option<Vec<f64>> {
        list.split(',')
            .map(|v| v.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect()
    };
    let mut q = numbers(robot)?;
    if q.len() != ROBOT_AXES {
        return None;
    }
    let external = rest
        .trim_start_matches(|c: char| c == ',' || c.is_whitespace())
        .strip_prefix('[')
        .and_then(|e| e.split_once(']'))
        .map(|(e, _)| e);
    if let Some(e) = external {
        q.extend(numbers(e)?.into_iter().take_while(|&v| !unused(v)));
    }
    Some(q)
}

/// Percent-encodes a form value.
pub fn form_encode(s: &str) -> String {
    let mut out = String::new();
    for b in s.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                out.push(b as char)
            }
            b' ' => out.push('+'),
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    out
}

/// Decodes a form value (`+` and `%XX`; a malformed escape is kept as it is).
pub fn form_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let escaped = (bytes[i] == b'%' && i + 3 <= bytes.len())
            .then(|| {
                std::str::from_utf8(&bytes[i + 1..i + 3])
                    .ok()
                    .and_then(|h| u8::from_str_radix(h, 16).ok())
            })
            .flatten();
        match (bytes[i], escaped) {
            (_, Some(v)) => {
                out.push(v);
                i += 3;
            }
            (b'+', None) => {
                out.push(b' ');
                i += 1;
            }
            (b, None) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_controller_joint_target() {
        let body = r#"{"_links":{"base":{"href":"http://127.0.0.1/rw/"}},"_embedded":{"_state":[{"_type":"ms-jointtarget","_title":"ROB_1","rax_1":"10.500000","rax_2":"-0.000000","rax_3":"30","rax_4":"0","rax_5":"45.25","rax_6":"-90","eax_a":"8999999488"}]}}"#;
        assert_eq!(
            joint_target(body).unwrap(),
            [10.5, 0.0, 30.0, 0.0, 45.25, -90.0]
        );
        assert!(joint_target("{}").is_err());
        assert!(joint_target("not json").is_err());
        let hal = r#"{"state":[{"_type":"ms-jointtarget","rax_1":"1","rax_2":"2","rax_3":"3","rax_4":"4","rax_5":"5","rax_6":"6"}]}"#;
        assert_eq!(joint_target(hal).unwrap()[5], 6.0);
        let bad = r#"{"_embedded":{"_state":[{"_type":"ms-jointtarget","rax_1":"x"}]}}"#;
        assert_eq!(joint_target(bad), Err(ParseError::Field("rax_1".into())));
    }

    #[test]
    fn a_seventh_axis_is_the_first_external_one() {
        let arm = [1.0, -2.5, 3.0, 0.0, 45.0, -90.0, 12.5];
        let lit = jointtarget_literal(&arm).unwrap();
        assert!(lit.ends_with("],[12.500000,9E9,9E9,9E9,9E9,9E9]]"), "{lit}");
        assert_eq!(parse_jointtarget_literal(&lit).as_deref(), Some(&arm[..]));
        assert_eq!(
            jointtarget_literal(&[0.0; 13]),
            Err(TooManyAxes { axes: 13 })
        );
        let body = r#"{"state":[{"_type":"ms-jointtarget","rax_1":"1","rax_2":"2","rax_3":"3","rax_4":"4","rax_5":"5","rax_6":"6","eax_a":"7.5","eax_b":"8999999488","eax_c":"3"}]}"#;
        assert_eq!(
            joint_target(body).unwrap(),
            [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.5],
            "the axes in use, up to the first that is not"
        );
    }

    #[test]
    fn literals_and_forms() {
        assert_eq!(
            jointtarget_literal(&[0.0, -30.0, 30.0, 0.0, 60.0, 0.0]).unwrap(),
            "[[0.000000,-30.000000,30.000000,0.000000,60.000000,0.000000],[9E9,9E9,9E9,9E9,9E9,9E9]]"
        );
        let lit = jointtarget_literal(&[1.0, -2.5, 3.0, 0.0, 45.0, -90.0]).unwrap();
        assert_eq!(
            parse_jointtarget_literal(&lit),
            Some(vec![1.0, -2.5, 3.0, 0.0, 45.0, -90.0])
        );
        assert_eq!(parse_jointtarget_literal("[[1,2,3]]"), None);
        assert_eq!(parse_jointtarget_literal("garbage"), None);
        let v = "[[1,2],[9E9]] x";
        assert_eq!(form_decode(&form_encode(v)), v);
        assert_eq!(form_decode("a%2"), "a%2");
    }
}

#[cfg(test)]
mod random_input {
    use super::*;
    use crate::digest::Challenge;

    /// A deterministic stand-in for the fuzz target in `drivers/fuzz`: random and truncated
    /// bodies and headers are parsed or refused without a panic.
    #[test]
    fn random_bodies_never_panic() {
        let sample = r#"{"_embedded":{"_state":[{"_type":"ms-jointtarget","rax_1":"1","rax_2":"2","rax_3":"3","rax_4":"4","rax_5":"5","rax_6":"6"}]}}"#;
        for cut in 0..sample.len() {
            let _ = joint_target(&sample[..cut]);
        }
        let mut state = 7u64;
        let alphabet = b"{}[]\":,_abcdefgrstx0123456789.-=% Digest\\";
        for len in 0..3000usize {
            let text: String = (0..len % 200)
                .map(|_| {
                    state = state
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1);
                    alphabet[(state >> 33) as usize % alphabet.len()] as char
                })
                .collect();
            let _ = joint_target(&text);
            let _ = symbol_value(&text);
            let _ = parse_jointtarget_literal(&text);
            let _ = Challenge::parse(&text);
            let _ = form_decode(&text);
        }
    }
}
