//! Tapping exploration on edged tops (paper §IV.E, Fig. 6). The edge regressor gives the
//! signed distance X from the palm centre to the nearest edge (positive when the palm centre
//! is over the object) and the yaw of the edge's outward normal in the palm frame; |X| beyond
//! the perceptual field (12 mm) means a flat top with no edge under the palm.
//!
//! 1. While the top is flat, tap in the search direction: up, across, and down until
//!    contact. (The paper lowers by a fixed 8 mm, the lift; descending until contact is the
//!    same on a flat top and never presses past the indentation limit where the surface
//!    under the new spot is higher.)
//! 2. On the first edge (distance D1, normal n): turn by the adjustment angle
//!    arctan(tan yaw) — the gripper looks the same after half a turn, so never more than
//!    90° — which puts the palm's x axis along ±n, and tap across, into the object.
//! 3. While flat, tap on; on the opposite edge (distance D2) the width is
//!    W = D1 + 24·n + D2 for n taps of 24 mm.
//! 4. Go to the middle: the palm is W − D2 in from the first edge, the middle W/2, so it
//!    moves back towards the first edge by W/2 − D2 (the paper's −(D2 + W/2) with its D2
//!    measured the other way), and turns so the fingers close along the normal of the edge
//!    that was seen nearer the palm centre.
//! 5. Optionally ([`TapConfig::cross_pass`], not in the paper), a rim's centre: the first pass
//!    crossed the rim on a chord, whose middle lies on the line through the centre at right
//!    angles to it. Tap along that line from the middle to the next edge; with the chord it
//!    fixes the circle, and the palm goes to its centre. A top whose edge is not where a rim's
//!    of that chord could be (within [`TapConfig::round_tolerance_mm`], e.g. a box's end) is
//!    no rim: the palm goes back to the first pass's middle, as in the paper.

use serde::{Deserialize, Serialize};
use tacpalm_core::{Pose, wrap_deg};

use crate::{StrategyError, check_positive, check_range, check_steps, touch::retouch};

/// Settings of the tapping exploration, as written in a scene file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TapConfig {
    /// Lift before each tap, mm (paper: 8).
    pub up_mm: f64,
    /// Horizontal length of each tap, mm (paper: 24, the width of the perceptual field).
    pub across_mm: f64,
    /// Taps allowed per search (first edge, then opposite edge) before the trial fails; in
    /// [1, 1000].
    pub max_taps: u32,
    /// Direction of the first-edge search, palm frame, degrees from the palm's x axis; in
    /// [−3600, 3600].
    pub search_direction_deg: f64,
    /// After the paper's pass, find a rim's centre: the pass crossed the rim on a chord, off
    /// its centre by (R − D1)·sin δ (δ the first normal's error); one tap or two along the
    /// line at right angles through the chord's middle find another edge, and the chord and
    /// that edge fix the circle. On a top that is no rim (a box's end is too far off) the
    /// palm goes back to the chord's middle. On by default (ours); off: the paper's strategy.
    pub cross_pass: bool,
    /// How far a rim's centre may lie from the first pass's chord middle, mm: (R − D1)·sin δ
    /// stays under 5 mm for δ up to 5° on rims up to 80 mm (R − D1 ≤ 52 mm). An edge that puts
    /// the centre further off, or a flat tap past W/2 + this from the middle (a flat tap at d
    /// shows no edge within d + `across_mm`/2: the taps span the perceptual field), is no rim.
    pub round_tolerance_mm: f64,
}

impl Default for TapConfig {
    fn default() -> Self {
        Self {
            up_mm: 8.0,
            across_mm: 24.0,
            max_taps: 8,
            search_direction_deg: 0.0,
            cross_pass: true,
            round_tolerance_mm: 5.0,
        }
    }
}

impl TapConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), StrategyError> {
        check_positive(&[
            ("up_mm", self.up_mm),
            ("across_mm", self.across_mm),
            ("round_tolerance_mm", self.round_tolerance_mm),
        ])?;
        check_steps("max_taps", self.max_taps, 1)?;
        check_range(
            &[("search_direction_deg", self.search_direction_deg)],
            -3600.0,
            3600.0,
            "finite and in [-3600, 3600] degrees",
        )
    }
}

/// An edge-regressor estimate.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct EdgeEstimate {
    /// Signed distance from the palm centre to the edge, mm (positive: over the object).
    pub x_mm: f64,
    /// Direction of the edge's outward normal, palm frame, degrees.
    pub yaw_deg: f64,
    /// The distance fell outside the perceptual field: a flat top, no edge under the palm.
    pub flat_top: bool,
}

/// The turn that puts the palm's x axis along an edge normal at `yaw_deg` (palm frame),
/// arctan(tan yaw) in degrees: in [−90, 90), since the gripper looks the same after half a
/// turn.
pub fn adjustment_angle_deg(yaw_deg: f64) -> f64 {
    wrap_deg(yaw_deg, 180.0)
}

/// What to do after a touch on an edged top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExploreStep {
    /// Lift and move through these waypoints (robot base frame), touch again, estimate again.
    Tap([Pose; 2]),
    /// Both edges found: these waypoints end above the grasp pose, centred across the width
    /// with the fingers closing along the edge normal; touch down there and grasp.
    Grasp {
        /// Waypoints, robot base frame.
        moves: [Pose; 2],
        /// Estimated width across the fingers at the grasp pose, mm: between the first
        /// pass's two edges — or, where the cross pass found a rim and the palm goes to its
        /// centre, the rim's diameter.
        width_mm: f64,
        /// The first pass's chord between its two edges, mm, where the cross pass found a rim
        /// (its width is then the diameter, longer than a chord off the centre).
        chord_mm: Option<f64>,
    },
}

/// The first pass's result, while the cross pass runs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FirstPass {
    /// Its width, mm.
    width_mm: f64,
    /// The direction the fingers will close along, robot base frame, degrees.
    across_deg: f64,
    /// The direction it tapped along, robot base frame, degrees: the cross pass runs at
    /// right angles to it, through the middle — a rim's centre lies on that line.
    chord_deg: f64,
    /// Its middle, where the cross pass starts, robot base frame.
    middle: Pose,
}

/// The first edge, once seen.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FirstEdge {
    /// D1, mm.
    distance_mm: f64,
    /// Its outward normal, robot base frame, degrees.
    normal_deg: f64,
}

/// Where the exploration stands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Tapping in the search direction; `taps` so far.
    FindFirst { taps: u32 },
    /// Tapping across from the first edge; `taps` so far (the first one turns the palm).
    Across { first: FirstEdge, taps: u32 },
}

/// The exploration of one edged object, one touch at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeExplorer {
    config: TapConfig,
    /// The fingers' closing axis, palm frame, degrees from the palm's x axis.
    closing_axis_deg: f64,
    stage: Stage,
    /// Set once the first pass is done and the cross pass runs.
    first_pass: Option<FirstPass>,
}

impl EdgeExplorer {
    /// A new exploration, before the first touch, for fingers that close along
    /// `closing_axis_deg` (palm frame, degrees from the palm's x axis: the gripper's
    /// [`tacpalm_core::FingerLayout::closing_axis_deg`]).
    pub fn new(config: TapConfig, closing_axis_deg: f64) -> Self {
        Self {
            config,
            closing_axis_deg,
            stage: Stage::FindFirst { taps: 0 },
            first_pass: None,
        }
    }

    /// The decision for an estimate made at palm pose `arm` (robot base frame).
    pub fn on_estimate(
        &mut self,
        arm: &Pose,
        estimate: &EdgeEstimate,
    ) -> Result<ExploreStep, StrategyError> {
        let c = self.config;
        let normal_deg = wrap_deg(arm.yaw + estimate.yaw_deg, 360.0);
        if let Some(pass) = self.first_pass
            && estimate.flat_top
            && !self.within_a_rims_reach(arm, &pass)
        {
            return Ok(self.not_round(arm, pass));
        }
        match self.stage {
            Stage::FindFirst { taps } if estimate.flat_top => {
                // The cross pass searches at right angles to the first pass's taps.
                let direction = match self.first_pass {
                    Some(pass) => pass.chord_deg + 90.0,
                    None => arm.yaw + c.search_direction_deg,
                };
                self.stage = Stage::FindFirst {
                    taps: self.count_tap(taps, "first")?,
                };
                Ok(ExploreStep::Tap(self.tap(arm, direction, arm.yaw)))
            }
            Stage::FindFirst { .. } => {
                if let Some(pass) = self.first_pass {
                    return Ok(self.centre_of_rim(arm, estimate, normal_deg, pass));
                }
                let first = FirstEdge {
                    distance_mm: estimate.x_mm,
                    normal_deg,
                };
                self.stage = Stage::Across { first, taps: 1 };
                let aligned = arm.yaw + adjustment_angle_deg(estimate.yaw_deg);
                Ok(ExploreStep::Tap(self.tap(arm, normal_deg + 180.0, aligned)))
            }
            Stage::Across { first, taps } => {
                // A flat top, or the first edge again (its normal still points the same way):
                // not across yet.
                let opposite = wrap_deg(normal_deg - first.normal_deg, 360.0).abs() > 90.0;
                if estimate.flat_top || !opposite {
                    self.stage = Stage::Across {
                        first,
                        taps: self.count_tap(taps, "opposite")?,
                    };
                    return Ok(ExploreStep::Tap(self.tap(
                        arm,
                        first.normal_deg + 180.0,
                        arm.yaw,
                    )));
                }
                Ok(self.end_pass(arm, first, taps, estimate.x_mm, normal_deg))
            }
        }
    }

    /// Counts one more tap of a search, or fails when the search has used them all.
    fn count_tap(&self, taps: u32, which: &'static str) -> Result<u32, StrategyError> {
        if taps >= self.config.max_taps {
            return Err(StrategyError::NoEdge {
                which,
                taps,
                across_mm: self.config.across_mm,
            });
        }
        Ok(taps + 1)
    }

    /// A tap of `across_mm` along `direction_deg` (robot base frame), turning to `yaw_deg`.
    fn tap(&self, arm: &Pose, direction_deg: f64, yaw_deg: f64) -> [Pose; 2] {
        let to = Pose {
            yaw: wrap_deg(yaw_deg, 360.0),
            ..along(arm, direction_deg, self.config.across_mm)
        };
        retouch(arm, &to, self.config.up_mm)
    }

    /// The end of a pass: the move to the middle between its edges — with the fingers across
    /// the width, or first the cross pass.
    fn end_pass(
        &mut self,
        arm: &Pose,
        first: FirstEdge,
        taps: u32,
        d2_mm: f64,
        normal2_deg: f64,
    ) -> ExploreStep {
        let width_mm = first.distance_mm + self.config.across_mm * f64::from(taps) + d2_mm;
        // Back towards the first edge by W/2 − D2, along the first edge's normal.
        let back = width_mm / 2.0 - d2_mm;
        // The width's direction from the edge seen nearer the palm centre: there more of the
        // skin presses on it (at |X| near the field's 12 mm only a rim of the skin does).
        let across_deg = if first.distance_mm.abs() <= d2_mm.abs() {
            first.normal_deg
        } else {
            normal2_deg + 180.0
        };
        let middle = along(arm, first.normal_deg, back);
        if !self.config.cross_pass {
            return self.grasp_at(arm, middle, across_deg, width_mm, None);
        }
        let pass = FirstPass {
            width_mm,
            across_deg,
            chord_deg: first.normal_deg,
            middle,
        };
        self.first_pass = Some(pass);
        ExploreStep::Tap(self.start_cross_pass(arm, &pass))
    }

    /// The cross pass's edge: with the first pass's chord it fixes the rim's circle. The
    /// centre lies on the cross pass's line, t from the chord's middle, with t² + (W/2)² =
    /// R² = (s − t)² for the edge at s along the line: t = (s² − (W/2)²) / 2s. A centre
    /// further off than the tolerance is no rim of the first pass's width: back to its middle.
    fn centre_of_rim(
        &self,
        arm: &Pose,
        estimate: &EdgeEstimate,
        normal_deg: f64,
        pass: FirstPass,
    ) -> ExploreStep {
        let line = pass.chord_deg + 90.0;
        // The palm is on the line; the edge lies `x_mm` further along it, ahead or behind as
        // its normal says (near a rim's centre line its normal runs along the line).
        let ahead = wrap_deg(normal_deg - line, 360.0).abs() <= 90.0;
        let s =
            along_line(&pass.middle, line, arm) + if ahead { 1.0 } else { -1.0 } * estimate.x_mm;
        let half = pass.width_mm / 2.0;
        let t = (s * s - half * half) / (2.0 * s);
        // (s = 0, an edge at the middle itself, is no rim of this chord either.)
        if !t.is_finite() || t.abs() > self.config.round_tolerance_mm {
            return self.not_round(arm, pass);
        }
        let centre = along(&pass.middle, line, t);
        let diameter_mm = 2.0 * half.hypot(t);
        self.grasp_at(
            arm,
            centre,
            pass.across_deg,
            diameter_mm,
            Some(pass.width_mm),
        )
    }

    /// The cross pass's first touch: its first tap from the middle, along the line at right
    /// angles to the first pass's taps (the middle itself shows no edge on any top wider than
    /// the field) — or the middle, where that tap would leave a top this narrow.
    fn start_cross_pass(&mut self, arm: &Pose, pass: &FirstPass) -> [Pose; 2] {
        let c = self.config;
        let (to, taps) = if c.across_mm <= pass.width_mm / 2.0 + c.round_tolerance_mm {
            (along(&pass.middle, pass.chord_deg + 90.0, c.across_mm), 1)
        } else {
            (pass.middle, 0)
        };
        self.stage = Stage::FindFirst { taps };
        retouch(arm, &to, c.up_mm)
    }

    /// In the cross pass, after a flat touch (no edge within `across_mm`/2 of the palm):
    /// whether a rim could still have its edge further out, within W/2 + the tolerance of the
    /// first pass's middle.
    fn within_a_rims_reach(&self, arm: &Pose, pass: &FirstPass) -> bool {
        let c = self.config;
        arm.planar_distance(&pass.middle) + c.across_mm / 2.0
            <= pass.width_mm / 2.0 + c.round_tolerance_mm
    }

    /// The cross pass has shown a top that is not round: back to the first pass's middle and
    /// grasp there, as the paper's pass would.
    fn not_round(&self, arm: &Pose, pass: FirstPass) -> ExploreStep {
        self.grasp_at(arm, pass.middle, pass.across_deg, pass.width_mm, None)
    }

    /// The move from `arm` to `middle` (robot base frame) with the fingers closing along
    /// `fingers_deg`, and the grasp there.
    fn grasp_at(
        &self,
        arm: &Pose,
        middle: Pose,
        fingers_deg: f64,
        width_mm: f64,
        chord_mm: Option<f64>,
    ) -> ExploreStep {
        let turn = wrap_deg(fingers_deg - self.closing_axis_deg - arm.yaw, 180.0);
        let to = Pose {
            yaw: wrap_deg(arm.yaw + turn, 360.0),
            ..middle
        };
        ExploreStep::Grasp {
            moves: retouch(arm, &to, self.config.up_mm),
            width_mm,
            chord_mm,
        }
    }
}

/// How far `arm` lies from `origin` along `direction_deg` (robot base frame), mm.
fn along_line(origin: &Pose, direction_deg: f64, arm: &Pose) -> f64 {
    let (s, c) = direction_deg.to_radians().sin_cos();
    (arm.x - origin.x) * c + (arm.y - origin.y) * s
}

/// `arm` moved `distance_mm` along `direction_deg` (robot base frame), height and yaw kept.
fn along(arm: &Pose, direction_deg: f64, distance_mm: f64) -> Pose {
    let (s, c) = direction_deg.to_radians().sin_cos();
    Pose {
        x: arm.x + c * distance_mm,
        y: arm.y + s * distance_mm,
        ..*arm
    }
}

#[cfg(test)]
mod tests;
