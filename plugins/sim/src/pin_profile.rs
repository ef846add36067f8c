//! How a pin tip looks in the raw frame: the grey-level profile of its stamp.
//!
//! The default is today's Gaussian blob (σ a third of the pin's image size). A real TacTip's
//! pin tips are flat white discs, seen through a lens that blurs their edge a little: after
//! the adaptive threshold such a pin keeps its own size, where a Gaussian's long tail makes
//! every pin about as wide as the threshold allows (issue 38: diameter ÷ spacing 0.55–0.63
//! against a real 0.40).

use serde::{Deserialize, Serialize};

use crate::check::{self, BadSetting};

/// Widest edge blur a disc pin may have, pixels.
pub const MAX_EDGE_PX: f64 = 20.0;

/// The grey-level profile of a pin tip's image.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum PinProfile {
    /// A Gaussian blob, σ a third of the pin's image size (at least 0.4 px): the default.
    #[default]
    Gaussian,
    /// A flat disc of the pin's image size whose edge falls off as a logistic step of
    /// `edge_px` pixels (the lens's blur); `edge_px` in (0, [`MAX_EDGE_PX`]].
    Disc {
        /// Width of the edge's fall-off, raw-frame pixels.
        edge_px: f64,
    },
}

impl PinProfile {
    /// Checks `edge_px` of a disc; the error names `pin_profile.edge_px`.
    pub fn validate(&self) -> Result<(), BadSetting> {
        match *self {
            PinProfile::Gaussian => Ok(()),
            PinProfile::Disc { edge_px } => {
                check::above("pin_profile.edge_px", edge_px, 0.0, MAX_EDGE_PX, "pixels")
            }
        }
    }
}

/// Level of a disc of radius `radius_px` with a logistic edge `edge_px` wide at `r_px` from its
/// centre, relative to its centre's (0–1; pixels throughout).
pub fn disc_level(r_px: f64, radius_px: f64, edge_px: f64) -> f64 {
    1.0 / (1.0 + ((r_px - radius_px) / edge_px).exp())
}

/// Reach of a disc stamp from its centre, pixels: where its level has fallen below 1e-3.
pub fn disc_reach_px(radius_px: f64, edge_px: f64) -> f64 {
    radius_px + 7.0 * edge_px
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_disc_is_flat_inside_and_half_at_its_edge() {
        assert!(disc_level(0.0, 3.0, 0.3) > 0.9999);
        assert!((disc_level(3.0, 3.0, 0.3) - 0.5).abs() < 1e-12);
        assert!(disc_level(disc_reach_px(3.0, 0.3), 3.0, 0.3) < 1e-3);
    }

    #[test]
    fn a_disc_pin_is_flat_topped_and_as_wide_as_its_image_size() {
        use crate::render::{CameraModel, Renderer};
        use crate::skin::{IndentationField, SkinModel};
        let mut field = IndentationField::default();
        let skin = SkinModel::default();
        field.compute(&skin, f64::NEG_INFINITY, |_, _| None);
        let camera = CameraModel {
            noise_sigma: 0.0,
            drift_amplitude: 0.0,
            pin_profile: PinProfile::Disc { edge_px: 0.3 },
            ..CameraModel::default()
        };
        let mut frame = image::GrayImage::new(1, 1);
        Renderer::new(camera, skin, 1)
            .expect("a valid camera")
            .render(&field, 0.0, &mut frame);
        // the centre pin: 140 px/rad × 1.5 mm / 25 mm = 8.4 px wide, centred at (160, 120)
        let level = |dx: u32| f64::from(frame.get_pixel(160 + dx, 120)[0]);
        let (peak, bg) = (camera.pin_peak, camera.background);
        assert!((level(0) - peak).abs() <= 1.0, "{}", level(0));
        assert!((level(2) - peak).abs() <= 2.0, "flat top: {}", level(2));
        assert!(
            (level(5) - bg).abs() <= 2.0,
            "dark past its edge: {}",
            level(5)
        );
    }

    #[test]
    fn edges_out_of_range_are_refused_by_name() {
        assert_eq!(PinProfile::default(), PinProfile::Gaussian);
        assert!(PinProfile::Disc { edge_px: 0.5 }.validate().is_ok());
        for edge_px in [0.0, -1.0, f64::NAN, 21.0] {
            let e = PinProfile::Disc { edge_px }.validate().unwrap_err();
            assert_eq!(e.field, "pin_profile.edge_px");
        }
    }
}
