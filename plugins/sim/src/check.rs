//! Range checks of the synthetic world's settings, as plain functions: each names the setting
//! by its path in the scene file (`camera.focal_px_per_rad`) and says the allowed range with
//! its unit, so a bad scene fails at load with a sentence that says how to fix it.

use tacpalm_core::Pose;

use crate::arm::MAX_WORKSPACE_MM;

/// A setting outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} must be {rule} (got {got})")]
pub struct BadSetting {
    /// The setting's path in the scene file, e.g. `camera.focal_px_per_rad`.
    pub field: String,
    /// The allowed values, in words, with the unit.
    pub rule: String,
    /// The value given, as written.
    pub got: String,
}

impl BadSetting {
    /// A setting `field` whose value `got` breaks `rule`.
    pub fn new(field: &str, rule: impl Into<String>, got: impl std::fmt::Display) -> Self {
        Self {
            field: field.to_string(),
            rule: rule.into(),
            got: got.to_string(),
        }
    }

    /// The same error with `section.` in front of the setting's path.
    pub fn within(mut self, section: &str) -> Self {
        self.field = format!("{section}.{}", self.field);
        self
    }
}

/// `Ok` if `value` is finite and in `[lo, hi]` (`unit` is written after the range).
pub fn closed(field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<(), BadSetting> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(BadSetting::new(
            field,
            format!("finite and in [{lo}, {hi}]{}", with_unit(unit)),
            float(value),
        ))
    }
}

/// `Ok` if `value` is finite and in `(lo, hi]`: above `lo`, at most `hi`.
pub fn above(field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<(), BadSetting> {
    if value.is_finite() && value > lo && value <= hi {
        Ok(())
    } else {
        Err(BadSetting::new(
            field,
            format!("finite and in ({lo}, {hi}]{}", with_unit(unit)),
            float(value),
        ))
    }
}

/// `Ok` if the count `value` is in `[lo, hi]`.
pub fn count(field: &str, value: u32, lo: u32, hi: u32, unit: &str) -> Result<(), BadSetting> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(BadSetting::new(
            field,
            format!("in [{lo}, {hi}]{}", with_unit(unit)),
            value,
        ))
    }
}

/// `Ok` if the pose's x, y and z are finite and within ±[`MAX_WORKSPACE_MM`] and its yaw
/// within ±3600 degrees (ten turns); the error names the coordinate (`z`).
pub fn pose(p: &Pose) -> Result<(), BadSetting> {
    let w = MAX_WORKSPACE_MM;
    closed("x", p.x, -w, w, "mm")?;
    closed("y", p.y, -w, w, "mm")?;
    closed("z", p.z, -w, w, "mm")?;
    closed("yaw", p.yaw, -3600.0, 3600.0, "degrees")
}

/// A value as a scene would write it: `1e308`, `-10.0`, `NaN`, `inf` (not 309 digits).
pub fn float(v: f64) -> String {
    format!("{v:?}")
}

fn with_unit(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_ranges_refuse_non_finite_and_outside_values() {
        assert!(closed("a", 0.0, 0.0, 1.0, "").is_ok());
        assert!(closed("a", 1.0, 0.0, 1.0, "").is_ok());
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.1, 1.1] {
            assert!(closed("a", bad, 0.0, 1.0, "").is_err(), "{bad}");
        }
        let e = closed("a", f64::NAN, 0.0, 1.0, "mm").unwrap_err();
        assert_eq!(e.to_string(), "a must be finite and in [0, 1] mm (got NaN)");
    }

    #[test]
    fn open_ranges_refuse_their_lower_end() {
        assert!(above("b", 0.0, 0.0, 5.0, "s").is_err());
        assert!(above("b", 5.0, 0.0, 5.0, "s").is_ok());
        let e = above("b", f64::INFINITY, 0.0, 5.0, "s").unwrap_err();
        assert_eq!(e.to_string(), "b must be finite and in (0, 5] s (got inf)");
    }

    #[test]
    fn counts_and_paths() {
        assert!(count("c", 30, 0, 30, "rings").is_ok());
        let e = count("c", 31, 0, 30, "rings").unwrap_err().within("skin");
        assert_eq!(e.to_string(), "skin.c must be in [0, 30] rings (got 31)");
    }
}
