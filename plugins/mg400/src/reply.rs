//! Replies: `ErrorID,{values},Name(params);` and Dobot's ErrorID scheme.

/// A well-formed reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// Dobot's ErrorID: 0 for success.
    pub error_id: i32,
    /// The values between the braces, split at top-level commas (none for `{}`).
    pub values: Vec<String>,
    /// The echoed command, `Name(params)`.
    pub echo: String,
}

/// What a non-zero ErrorID means (Dobot TCP/IP protocol, "ErrorID" table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DobotError {
    /// −1: received but not executed.
    #[error("the controller received the command but did not execute it (ErrorID -1)")]
    NotExecuted,
    /// −2: the robot is in alarm state.
    #[error("the robot is in alarm state (ErrorID -2): clear the alarm (ClearError) and resend")]
    Alarm,
    /// −3: emergency stop.
    #[error("the robot is emergency-stopped (ErrorID -3): release the stop, then ClearError")]
    EmergencyStop,
    /// −4: powered off.
    #[error("the robot is powered off (ErrorID -4): power it on and EnableRobot")]
    PowerOff,
    /// −10000: unknown command.
    #[error("the controller does not know this command (ErrorID -10000)")]
    UnknownCommand,
    /// −20000: wrong number of parameters.
    #[error("wrong number of parameters (ErrorID -20000)")]
    WrongParameterCount,
    /// −3000n: parameter n has the wrong type.
    #[error("parameter {param} has the wrong type (ErrorID -{code})", code = 30000 + u32::from(*param))]
    WrongParameterType {
        /// The parameter, from 1.
        param: u8,
    },
    /// −4000n: parameter n is out of range.
    #[error("parameter {param} is out of range (ErrorID -{code})", code = 40000 + u32::from(*param))]
    ParameterOutOfRange {
        /// The parameter, from 1.
        param: u8,
    },
    /// Any other code.
    #[error("the controller answered ErrorID {0}")]
    Other(i32),
}

impl DobotError {
    /// The meaning of a non-zero ErrorID; `None` for 0 (success).
    pub fn from_id(id: i32) -> Option<Self> {
        Some(match id {
            0 => return None,
            -1 => DobotError::NotExecuted,
            -2 => DobotError::Alarm,
            -3 => DobotError::EmergencyStop,
            -4 => DobotError::PowerOff,
            -10000 => DobotError::UnknownCommand,
            -20000 => DobotError::WrongParameterCount,
            -30099..=-30001 => DobotError::WrongParameterType {
                param: (-30000 - id) as u8,
            },
            -40099..=-40001 => DobotError::ParameterOutOfRange {
                param: (-40000 - id) as u8,
            },
            other => DobotError::Other(other),
        })
    }
}

/// Why a reply could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// Nothing but whitespace arrived.
    #[error("empty reply from the controller")]
    Empty,
    /// The `;` that ends every reply is missing.
    #[error("reply `{0}` does not end with `;`: a partial read, or not a Dobot controller")]
    NoTerminator(String),
    /// The ErrorID is not an integer.
    #[error("reply `{0}` does not start with an integer ErrorID")]
    BadErrorId(String),
    /// The `{values}` part is missing or its braces do not balance.
    #[error("reply `{0}` has no balanced `{{values}}` after the ErrorID")]
    BadValues(String),
    /// The echoed command is missing or malformed.
    #[error("reply `{0}` does not echo a command `Name(params)`")]
    BadEcho(String),
}

/// At most this much of a bad reply is quoted in errors.
const QUOTE: usize = 80;

fn quote(text: &str) -> String {
    text.chars().take(QUOTE).collect()
}

/// Parses one reply.
pub fn parse_reply(text: &str) -> Result<Reply, ReplyError> {
    let text = text.trim();
    if text.is_empty() {
        return Err(ReplyError::Empty);
    }
    let body = text
        .strip_suffix(';')
        .ok_or_else(|| ReplyError::NoTerminator(quote(text)))?;
    let (id, rest) = body
        .split_once(',')
        .ok_or_else(|| ReplyError::BadErrorId(quote(text)))?;
    let error_id: i32 = id
        .trim()
        .parse()
        .map_err(|_| ReplyError::BadErrorId(quote(text)))?;
    let rest = rest.trim_start();
    let inner = rest
        .strip_prefix('{')
        .ok_or_else(|| ReplyError::BadValues(quote(text)))?;
    let close = matching_brace(inner).ok_or_else(|| ReplyError::BadValues(quote(text)))?;
    let values = split_top_level(&inner[..close]);
    let echo = inner[close + 1..]
        .trim_start()
        .strip_prefix(',')
        .map(str::trim)
        .filter(|e| is_echo(e))
        .ok_or_else(|| ReplyError::BadEcho(quote(text)))?;
    Ok(Reply {
        error_id,
        values,
        echo: echo.to_string(),
    })
}

impl Reply {
    /// `Ok` for ErrorID 0, else the error it stands for.
    pub fn check(&self) -> Result<&Self, DobotError> {
        match DobotError::from_id(self.error_id) {
            None => Ok(self),
            Some(e) => Err(e),
        }
    }

    /// True if the echo is this very command: the same name (letter case aside) and the same
    /// parameters, each equal as text or as a number (so `MovL(1.5,…)` echoed as
    /// `MovL(1.500000,…)` matches, and a late reply to `MovL(a)` never passes for `MovL(b)`).
    pub fn echoes_wire(&self, wire: &str) -> bool {
        let (Some((name, params)), Some((echo_name, echo_params))) =
            (split_call(wire), split_call(&self.echo))
        else {
            return false;
        };
        name.eq_ignore_ascii_case(echo_name)
            && params.len() == echo_params.len()
            && params
                .iter()
                .zip(&echo_params)
                .all(|(a, b)| same_parameter(a, b))
    }

    /// The values as numbers; `None` if any is not one.
    pub fn numbers(&self) -> Option<Vec<f64>> {
        self.values.iter().map(|v| v.trim().parse().ok()).collect()
    }
}

/// Index of the `}` that closes the brace opened just before `s` (nested braces counted).
fn matching_brace(s: &str) -> Option<usize> {
    let mut depth = 1usize;
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(i);
                }
            }
            _ => {}
        }
    }
    None
}

/// Splits at commas outside brackets and braces; empty input gives no values.
fn split_top_level(s: &str) -> Vec<String> {
    if s.trim().is_empty() {
        return Vec::new();
    }
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0usize);
    for (i, c) in s.char_indices() {
        match c {
            '[' | '{' | '(' => depth += 1,
            ']' | '}' | ')' => depth -= 1,
            ',' if depth == 0 => {
                out.push(s[start..i].trim().to_string());
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(s[start..].trim().to_string());
    out
}

/// `Name(p1,p2)` → (`Name`, [`p1`, `p2`]), parameters trimmed; `None` if not of that shape.
fn split_call(text: &str) -> Option<(&str, Vec<&str>)> {
    let (name, rest) = text.trim().split_once('(')?;
    let params = rest.strip_suffix(')')?;
    let params = if params.trim().is_empty() {
        Vec::new()
    } else {
        params.split(',').map(str::trim).collect()
    };
    Some((name.trim(), params))
}

/// Two parameters are the same as text, or as finite numbers within a millionth (the
/// six decimals commands carry).
fn same_parameter(a: &str, b: &str) -> bool {
    if a == b {
        return true;
    }
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => {
            x.is_finite() && y.is_finite() && (x - y).abs() <= 1e-6 * x.abs().max(1.0)
        }
        _ => false,
    }
}

/// `Name(params)` with an identifier name and a final `)`.
fn is_echo(s: &str) -> bool {
    match s.split_once('(') {
        Some((name, params)) => {
            !name.is_empty()
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && params.ends_with(')')
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_values_and_echo() {
        let r = parse_reply("0,{250.000000,0.000000,50.000000,0.000000,0,0},GetPose();").unwrap();
        assert_eq!(r.error_id, 0);
        assert_eq!(r.numbers().unwrap(), vec![250.0, 0.0, 50.0, 0.0, 0.0, 0.0]);
        assert!(r.echoes_wire("getpose()"));
        let r = parse_reply("0,{},EnableRobot();\n").unwrap();
        assert!(r.values.is_empty() && r.check().is_ok());
        let r = parse_reply("0,{[[],[],[],[],[],[],[]]},GetErrorID();").unwrap();
        assert_eq!(r.values, vec!["[[],[],[],[],[],[],[]]"]);
    }

    #[test]
    fn error_ids_map_to_typed_errors() {
        let r = parse_reply("-10000,{},Mov(-500,100,200,150);").unwrap();
        assert_eq!(r.check(), Err(DobotError::UnknownCommand));
        assert_eq!(
            DobotError::from_id(-40002),
            Some(DobotError::ParameterOutOfRange { param: 2 })
        );
        assert_eq!(
            DobotError::from_id(-30001),
            Some(DobotError::WrongParameterType { param: 1 })
        );
        assert_eq!(DobotError::from_id(-7), Some(DobotError::Other(-7)));
        assert!(
            DobotError::ParameterOutOfRange { param: 3 }
                .to_string()
                .contains("-40003")
        );
    }

    #[test]
    fn a_reply_matches_only_the_very_command_it_echoes() {
        let r = parse_reply("0,{},MovL(300.000000,0.000000,-50.000000,0.000000);").unwrap();
        assert!(r.echoes_wire("MovL(300.000000,0.000000,-50.000000,0.000000)"));
        assert!(r.echoes_wire("movl(300,0,-50,0)"));
        assert!(!r.echoes_wire("MovL(300.000000,0.000000,-53.000000,0.000000)"));
        assert!(!r.echoes_wire("MovJ(300.000000,0.000000,-50.000000,0.000000)"));
        assert!(!r.echoes_wire("MovL(300.000000,0.000000,-50.000000)"));
        let r = parse_reply("0,{},DO(1,0);").unwrap();
        assert!(r.echoes_wire("DO(1,0)") && !r.echoes_wire("DO(1,1)") && !r.echoes_wire("DO(2,0)"));
        let r = parse_reply("0,{},EnableRobot();").unwrap();
        assert!(r.echoes_wire("EnableRobot()") && !r.echoes_wire("EnableRobot(1)"));
        let r = parse_reply("0,{},MovL(nan,0,0,0);").unwrap();
        assert!(!r.echoes_wire("MovL(1,0,0,0)"));
    }

    #[test]
    fn malformed_replies_are_errors_that_quote_them() {
        assert_eq!(parse_reply("  "), Err(ReplyError::Empty));
        assert!(matches!(
            parse_reply("0,{},EnableRobot()"),
            Err(ReplyError::NoTerminator(_))
        ));
        assert!(matches!(
            parse_reply("x,{},A();"),
            Err(ReplyError::BadErrorId(_))
        ));
        assert!(matches!(
            parse_reply("0,{1,2,A();"),
            Err(ReplyError::BadValues(_))
        ));
        assert!(matches!(
            parse_reply("0,{1},;"),
            Err(ReplyError::BadEcho(_))
        ));
    }
}
