//! Grip reach: the grasp pressure from the object's size as the strategy measured it, and the
//! refusal of objects the fingers cannot hold — before the grasp, with the reason.
//!
//! - An edged top's width is `W` from tapping (across the closing axis: the edge normal lies
//!   along it).
//! - A curved top's width comes from the touch height `h` above the support the scene states
//!   (`strategy.grasp.support_z_mm`, robot base frame): a standing dome (`sphere`) of radius
//!   `r` has its top `r` above the support, so its width is `2h`; a lying cylinder or egg
//!   (`cylinder`, `ellipsoid`) is as wide across its long axis as it is high, `h`. M1's
//!   `curved` may be either: it takes `h`, the narrower reading, which asks the more pressure
//!   and refuses only what is too wide even so. For the same reason a top counts as a dome
//!   only when every touch of the trial said `sphere` ([`CurvedShape::narrower`]): misread
//!   as a dome, a lying object would get too little pressure; misread the other way, a dome
//!   only gets a firmer grip.
//! - The touch height is the palm apex's z where contact was declared at the grasp pose (the
//!   arm's pose is the apex's): at or just below the object's top, so the width errs narrow
//!   (more pressure). A false contact above the object (a noise burst) errs wide: it can
//!   make a holdable object read too wide and be refused.
//!
//! Then the fingers close to the pressure at which an unloaded fingertip of the gripper's
//! nominal reach model ([`FingerReach`]) lies `reach_margin_mm` inside the object's half
//! width (so they press on it), never below the configured gentle `pressure_kpa`. Objects
//! wider than the finger roots, or that would need more than the gripper's cap, are refused.

use tacpalm_core::FingerReach;

use crate::StrategyError;

/// How the strategy knows the object's width across the closing axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Width {
    /// Measured by tapping across an edged top, mm.
    Tapped(f64),
    /// From the touch height above the support, mm, for a curved top of this shape.
    Touched {
        /// The top's height above the support, mm.
        height_mm: f64,
        /// What the perception class says of the shape.
        shape: CurvedShape,
    },
}

/// What a curved class says about how wide the object is for its height.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurvedShape {
    /// A dome standing on the support (`sphere`): width = 2 × height.
    Dome,
    /// Lying on its side (`cylinder`, `ellipsoid`, M1's `curved`): width = height.
    Lying,
}

impl CurvedShape {
    /// The shape of a curved perception class: `sphere…` a dome, any other a lying shape.
    pub fn of_class(class: &str) -> Self {
        if class.starts_with("sphere") {
            Self::Dome
        } else {
            Self::Lying
        }
    }

    /// The narrower reading of this one and `earlier` (a lying shape is half a dome's width
    /// for the same height): once any touch read a lying shape, the object counts as one.
    pub fn narrower(self, earlier: Option<Self>) -> Self {
        if earlier == Some(Self::Lying) {
            Self::Lying
        } else {
            self
        }
    }
}

impl Width {
    /// The width across the closing axis, mm.
    pub fn mm(&self) -> f64 {
        match *self {
            Width::Tapped(w) => w,
            Width::Touched { height_mm, shape } => match shape {
                CurvedShape::Dome => 2.0 * height_mm,
                CurvedShape::Lying => height_mm,
            },
        }
    }
}

/// The width of a curved top of `shape`, touched with the palm apex at `touch_z_mm` above a
/// support at `support_z_mm` (both robot base frame z, mm). Fails when the touch is not above
/// the support: the stated support height is wrong for this object.
pub fn touched_width(
    shape: CurvedShape,
    touch_z_mm: f64,
    support_z_mm: f64,
) -> Result<Width, StrategyError> {
    let height_mm = touch_z_mm - support_z_mm;
    if !(height_mm > 0.0 && height_mm.is_finite()) {
        return Err(StrategyError::BelowSupport {
            touch_z_mm,
            support_z_mm,
        });
    }
    Ok(Width::Touched { height_mm, shape })
}

/// The pressure to close at for an object `width` wide, kPa: where the nominal free
/// fingertip lies `margin_mm` inside its half width, never below `gentle_kpa`. Refused when
/// the object is wider than the finger roots (`2 × root_radius_mm`) or would need more than
/// the cap.
pub fn grasp_pressure_kpa(
    width: Width,
    reach: &FingerReach,
    gentle_kpa: f64,
    margin_mm: f64,
) -> Result<f64, StrategyError> {
    let width_mm = width.mm();
    let roots_mm = 2.0 * reach.root_radius_mm;
    if width_mm.is_nan() || width_mm > roots_mm {
        return Err(StrategyError::TooWide {
            width_mm,
            how: how_measured(width),
            roots_mm,
        });
    }
    let needed_kpa = reach
        .pressure_for_free_radius(width_mm / 2.0 - margin_mm)
        .max(gentle_kpa);
    if needed_kpa > reach.max_kpa {
        return Err(StrategyError::BeyondCap {
            width_mm,
            how: how_measured(width),
            needed_kpa,
            max_kpa: reach.max_kpa,
        });
    }
    Ok(needed_kpa)
}

fn how_measured(width: Width) -> &'static str {
    match width {
        Width::Tapped(_) => "measured by tapping",
        Width::Touched {
            shape: CurvedShape::Dome,
            ..
        } => "twice the dome's touch height above the support",
        Width::Touched {
            shape: CurvedShape::Lying,
            ..
        } => "the lying object's touch height above the support",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> FingerReach {
        FingerReach {
            root_radius_mm: 45.0,
            closing_mm_per_kpa: 1.0,
            max_kpa: 60.0,
        }
    }

    #[test]
    fn a_narrow_object_gets_the_pressure_that_reaches_it_a_wide_one_the_gentle_one() {
        let r = nominal();
        // A 30 mm dome: its half width 15 mm, the fingertip set 5 mm inside: 35 kPa.
        let dome = touched_width(CurvedShape::Dome, -85.0, -100.0).unwrap();
        assert_eq!(dome.mm(), 30.0);
        assert_eq!(grasp_pressure_kpa(dome, &r, 25.0, 5.0), Ok(35.0));
        // A 25 mm lying cylinder (M3's signed class): 37.5 kPa.
        let cylinder = touched_width(CurvedShape::of_class("cylinder+"), -75.0, -100.0).unwrap();
        assert_eq!(grasp_pressure_kpa(cylinder, &r, 25.0, 5.0), Ok(37.5));
        // A 60 mm rim needs less than the gentle grasp: the gentle grasp.
        assert_eq!(
            grasp_pressure_kpa(Width::Tapped(60.0), &r, 25.0, 5.0),
            Ok(25.0)
        );
        // Narrower than twice the margin: the fingertips set at the axis.
        assert_eq!(
            grasp_pressure_kpa(Width::Tapped(6.0), &r, 25.0, 5.0),
            Ok(45.0)
        );
    }

    #[test]
    fn objects_wider_than_the_roots_or_beyond_the_cap_are_refused_with_the_reason() {
        let r = nominal();
        let e = grasp_pressure_kpa(Width::Tapped(100.0), &r, 25.0, 5.0).unwrap_err();
        assert!(matches!(e, StrategyError::TooWide { .. }), "{e}");
        let text = e.to_string();
        assert!(
            text.contains("100.0 mm") && text.contains("90.0 mm"),
            "{text}"
        );
        // Exactly at the roots is still taken; NaN never is.
        assert!(grasp_pressure_kpa(Width::Tapped(90.0), &r, 25.0, 5.0).is_ok());
        assert!(grasp_pressure_kpa(Width::Tapped(f64::NAN), &r, 25.0, 5.0).is_err());
        let capped = FingerReach { max_kpa: 30.0, ..r };
        let dome = touched_width(CurvedShape::Dome, -85.0, -100.0).unwrap();
        let e = grasp_pressure_kpa(dome, &capped, 25.0, 5.0).unwrap_err();
        assert!(matches!(e, StrategyError::BeyondCap { .. }), "{e}");
        assert!(e.to_string().contains("35.0 kPa"), "{e}");
    }

    #[test]
    fn shapes_read_their_width_from_the_height_and_a_touch_below_the_support_is_an_error() {
        let at = |class| {
            touched_width(CurvedShape::of_class(class), -60.0, -100.0)
                .unwrap()
                .mm()
        };
        assert_eq!(at("sphere"), 80.0);
        assert_eq!(at("ellipsoid-"), 40.0);
        assert_eq!(at("cylinder"), 40.0);
        assert_eq!(at("curved"), 40.0);
        let e = touched_width(CurvedShape::Dome, -101.0, -100.0).unwrap_err();
        assert!(e.to_string().contains("support_z_mm"), "{e}");
        // An egg read as an ellipsoid, then as a sphere at its apex, stays lying.
        let (dome, lying) = (CurvedShape::Dome, CurvedShape::Lying);
        assert_eq!(dome.narrower(Some(lying)), lying);
        assert_eq!(dome.narrower(Some(dome)), dome);
        assert_eq!(dome.narrower(None), dome);
        assert_eq!(lying.narrower(Some(dome)), lying);
    }
}
