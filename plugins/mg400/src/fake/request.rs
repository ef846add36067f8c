//! A request as Dobot's clients write it: `Name(p1,p2,…,Key=value,…)`. Parameters are split
//! at top-level commas only, so a group such as `{0,50,1,0}` (Dobot's documents) or
//! `(0, 50, 1, 0)` (what the Python client's `str()` of a tuple gives) stays one parameter;
//! `Key=value` parameters (`SpeedL=50`, `User=1`) are optional settings of motion commands.
//! Every accessor answers Dobot's ErrorIDs: −20000 for a count, −3000N for the type and
//! −4000N for the range of parameter N (from 1).

use super::robot::error_id;

/// What a command answers: its values (the text inside `{}`) or an ErrorID.
pub(super) type Answer = Result<String, i32>;

/// A parsed request.
#[derive(Debug)]
pub(super) struct Call<'a> {
    /// Positional parameters, trimmed.
    pub positional: Vec<&'a str>,
    /// `Key=value` parameters: (position from 1, key, value).
    pub keywords: Vec<(usize, &'a str, &'a str)>,
}

/// `Name(params)` → (name, call); `None` if it is not of that shape (the reply is −10000).
pub(super) fn parse(text: &str) -> Option<(&str, Call<'_>)> {
    let (name, rest) = text.split_once('(')?;
    let name = name.trim();
    let inner = rest.strip_suffix(')')?;
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric()) {
        return None;
    }
    let mut call = Call {
        positional: Vec::new(),
        keywords: Vec::new(),
    };
    if inner.trim().is_empty() {
        return Some((name, call));
    }
    for (k, piece) in split_top(inner)?.into_iter().enumerate() {
        let piece = piece.trim();
        match piece.split_once('=') {
            Some((key, value)) if is_identifier(key.trim()) => {
                call.keywords.push((k + 1, key.trim(), value.trim()))
            }
            // A positional parameter after a keyword one is out of place: its type is wrong.
            _ if !call.keywords.is_empty() => call.keywords.push((k + 1, "", piece)),
            _ => call.positional.push(piece),
        }
    }
    Some((name, call))
}

fn is_identifier(s: &str) -> bool {
    s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric())
}

/// Splits at commas outside `()` and `{}`; `None` if the brackets do not balance.
fn split_top(s: &str) -> Option<Vec<&str>> {
    let (mut depth, mut start, mut out) = (0i32, 0usize, Vec::new());
    for (i, c) in s.char_indices() {
        match c {
            '(' | '{' | '[' => depth += 1,
            ')' | '}' | ']' => {
                depth -= 1;
                if depth < 0 {
                    return None;
                }
            }
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    (depth == 0).then(|| {
        out.push(&s[start..]);
        out
    })
}

/// Where a request read from a stream ends: the `)` that closes its first `(` (or a `)` seen
/// before any `(`), so that groups inside it do not cut it short.
pub(super) fn request_end(buf: &[u8]) -> Option<usize> {
    let mut depth = 0i32;
    for (i, &b) in buf.iter().enumerate() {
        match b {
            b'(' => depth += 1,
            b')' if depth <= 1 => return Some(i),
            b')' => depth -= 1,
            _ => {}
        }
    }
    None
}

fn type_error(k: usize) -> i32 {
    error_id::PARAM_TYPE - k as i32
}

fn range_error(k: usize) -> i32 {
    error_id::PARAM_RANGE - k as i32
}

impl<'a> Call<'a> {
    /// −20000 unless the positional count is one of `counts`; −3000N for a keyword here.
    pub fn expect(&self, counts: &[usize]) -> Result<(), i32> {
        if let Some(&(k, ..)) = self.keywords.first() {
            if !counts.contains(&self.positional.len()) {
                return Err(error_id::PARAM_COUNT);
            }
            return Err(type_error(k));
        }
        if counts.contains(&self.positional.len()) {
            Ok(())
        } else {
            Err(error_id::PARAM_COUNT)
        }
    }

    /// −20000 unless the positional count is in `counts` (keywords checked separately).
    pub fn expect_positional(&self, counts: &[usize]) -> Result<(), i32> {
        if counts.contains(&self.positional.len()) {
            Ok(())
        } else {
            Err(error_id::PARAM_COUNT)
        }
    }

    /// Positional parameter `k` (from 0) as a finite number.
    pub fn num(&self, k: usize) -> Result<f64, i32> {
        number(self.positional.get(k).copied().unwrap_or("")).ok_or(type_error(k + 1))
    }

    /// Positional parameter `k` (from 0) as a number within `lo..=hi`.
    pub fn num_in(&self, k: usize, lo: f64, hi: f64) -> Result<f64, i32> {
        let v = self.num(k)?;
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(range_error(k + 1))
        }
    }

    /// Positional parameter `k` (from 0) as an integer within `lo..=hi`.
    pub fn int_in(&self, k: usize, lo: i64, hi: i64) -> Result<i64, i32> {
        let v = self.num(k)?;
        if v.fract() != 0.0 {
            return Err(type_error(k + 1));
        }
        if (lo as f64..=hi as f64).contains(&v) {
            Ok(v as i64)
        } else {
            Err(range_error(k + 1))
        }
    }

    /// Positional parameter `k` (from 0) as text, without surrounding quotes.
    pub fn text(&self, k: usize) -> Result<&'a str, i32> {
        let t = self.positional.get(k).copied().unwrap_or("");
        let t = t.trim_matches(|c| c == '"' || c == '\'').trim();
        if t.is_empty() {
            Err(type_error(k + 1))
        } else {
            Ok(t)
        }
    }

    /// Positional parameter `k` (from 0) as a group of numbers: `{a,b}`, `(a, b)` or a bare
    /// `a` (one value); quotes around it are dropped.
    pub fn group(&self, k: usize) -> Result<Vec<f64>, i32> {
        let t = self.positional.get(k).copied().unwrap_or("");
        let t = t.trim().trim_matches(|c| c == '"' || c == '\'');
        let inner = t
            .strip_prefix('{')
            .and_then(|s| s.strip_suffix('}'))
            .or_else(|| t.strip_prefix('(').and_then(|s| s.strip_suffix(')')))
            .unwrap_or(t);
        inner
            .split(',')
            .map(|v| number(v).ok_or(type_error(k + 1)))
            .collect()
    }

    /// The `Key=value` settings, each a number within `lo..=hi` and with a key from
    /// `allowed` (letter case aside): (lower-case key, value). A repeated key: the last wins.
    pub fn settings(&self, allowed: &[(&str, f64, f64)]) -> Result<Vec<(String, f64)>, i32> {
        let mut out: Vec<(String, f64)> = Vec::new();
        for &(k, key, value) in &self.keywords {
            let Some(&(_, lo, hi)) = allowed.iter().find(|(a, ..)| a.eq_ignore_ascii_case(key))
            else {
                return Err(type_error(k));
            };
            let v = number(value).ok_or(type_error(k))?;
            if !(lo..=hi).contains(&v) {
                return Err(range_error(k));
            }
            out.retain(|(o, _)| !o.eq_ignore_ascii_case(key));
            out.push((key.to_ascii_lowercase(), v));
        }
        Ok(out)
    }
}

/// A finite number, or `None`.
fn number(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// The value of `key` among parsed settings.
pub(super) fn setting(settings: &[(String, f64)], key: &str) -> Option<f64> {
    settings.iter().find(|(k, _)| k == key).map(|&(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_keywords_and_spaces_are_split_as_dobots_clients_write_them() {
        let (name, c) =
            parse("MovLIO(1.0,2,3,4,(0, 50, 1, 0),{1,1,2,1},SpeedL=50, AccL=1)").unwrap();
        assert_eq!(name, "MovLIO");
        assert_eq!(c.positional.len(), 6);
        assert_eq!(c.group(4).unwrap(), vec![0.0, 50.0, 1.0, 0.0]);
        assert_eq!(c.group(5).unwrap(), vec![1.0, 1.0, 2.0, 1.0]);
        let s = c
            .settings(&[("SpeedL", 1.0, 100.0), ("AccL", 1.0, 100.0)])
            .unwrap();
        assert_eq!(setting(&s, "speedl"), Some(50.0));
        let (_, c) = parse("RelMovJUser(1.000000,0,0,0, 0)").unwrap();
        assert_eq!(c.int_in(4, 0, 9), Ok(0));
        assert!(parse("MovL(1,(2,3)").is_none());
        assert_eq!(request_end(b"MovLIO(1,(0, 50, 1, 0))GetPose()"), Some(22));
        assert_eq!(request_end(b"garbage)"), Some(7));
        assert_eq!(request_end(b"MovLIO(1,(0"), None);
    }

    #[test]
    fn bad_parameters_get_dobots_error_ids() {
        let (_, c) = parse("X(1,x,500,SpeedL=R)").unwrap();
        assert_eq!(c.num(1), Err(-30002));
        assert_eq!(c.int_in(2, 1, 100), Err(-40003));
        assert_eq!(c.settings(&[("SpeedL", 1.0, 100.0)]), Err(-30004));
        assert_eq!(c.expect(&[3]), Err(-30004));
        assert_eq!(c.expect(&[2]), Err(-20000));
        let (_, c) = parse("X(1,Foo=2)").unwrap();
        assert_eq!(c.settings(&[("SpeedL", 1.0, 100.0)]), Err(-30002));
    }
}
