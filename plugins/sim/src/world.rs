//! The synthetic world as plain data and functions: one object on a table, the palm skin and
//! its camera. The plugin wraps this; calibration and tools call it directly.

use image::GrayImage;
use serde::{Deserialize, Serialize};
use tacpalm_core::Pose;

use crate::arm::MAX_WORKSPACE_MM;
use crate::check::{self, BadSetting};
use crate::instance::SensorInstance;
use crate::objects::{EDGE_FILLET_MM, Family, MAX_SIZE_MM, ObjectSpec, Pose2};
use crate::render::{CameraModel, RenderError, Renderer};
use crate::skin::{IndentationField, SkinModel};

/// An object standing on the table: its body frame's pose in the robot base frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacedObject {
    /// The shape family.
    pub family: Family,
    /// Its size, mm (see [`Family`]); above 2, at most [`MAX_SIZE_MM`].
    pub size_mm: f64,
    /// Body-frame origin, robot base frame x, mm; in [−2000, 2000].
    pub x_mm: f64,
    /// Body-frame origin, robot base frame y, mm; in [−2000, 2000].
    pub y_mm: f64,
    /// Body-frame yaw, degrees; in [−3600, 3600].
    pub yaw_deg: f64,
    /// Its mass, g, in (0, 20 000]; absent: printed at
    /// [`PRINT_DENSITY_G_CM3`](crate::objects::PRINT_DENSITY_G_CM3).
    #[serde(default)]
    pub mass_g: Option<f64>,
}

impl PlacedObject {
    /// Checks its size, place and mass; the error names the field (`size_mm`).
    pub fn validate(&self) -> Result<(), BadSetting> {
        if ObjectSpec::new(self.family, self.size_mm).is_err() {
            let rule = format!(
                "finite, above {} and at most {MAX_SIZE_MM} mm",
                2.0 * EDGE_FILLET_MM
            );
            return Err(BadSetting::new("size_mm", rule, check::float(self.size_mm)));
        }
        check::closed("x_mm", self.x_mm, -MAX_WORKSPACE_MM, MAX_WORKSPACE_MM, "mm")?;
        check::closed("y_mm", self.y_mm, -MAX_WORKSPACE_MM, MAX_WORKSPACE_MM, "mm")?;
        check::closed("yaw_deg", self.yaw_deg, -3600.0, 3600.0, "degrees")?;
        match self.mass_g {
            Some(mass) => check::above("mass_g", mass, 0.0, 20_000.0, "g"),
            None => Ok(()),
        }
    }

    /// The object's shape.
    pub fn spec(&self) -> ObjectSpec {
        ObjectSpec {
            family: self.family,
            size_mm: self.size_mm,
        }
    }

    /// Places `spec` so that, seen from a palm at `palm` (robot base frame), its feature has
    /// the relative pose `feature` (palm frame).
    pub fn with_feature_at(spec: ObjectSpec, palm: &Pose, feature: Pose2) -> Self {
        let at_palm = Self {
            family: spec.family,
            size_mm: spec.size_mm,
            x_mm: palm.x,
            y_mm: palm.y,
            yaw_deg: palm.yaw,
            mass_g: None,
        };
        at_palm.moved_to(palm, spec.body_from_feature(feature))
    }

    /// Its mass, g.
    pub fn mass(&self) -> f64 {
        self.mass_g.unwrap_or_else(|| self.spec().mass_g())
    }

    /// Where its body frame lies in the palm frame of a palm at `palm` (robot base frame).
    pub fn body_in_palm(&self, palm: &Pose) -> Pose2 {
        let (ps, pc) = palm.yaw.to_radians().sin_cos();
        let (dx, dy) = (self.x_mm - palm.x, self.y_mm - palm.y);
        Pose2 {
            x: pc * dx + ps * dy,
            y: -ps * dx + pc * dy,
            yaw_deg: self.yaw_deg - palm.yaw,
        }
    }

    /// The same object with its body frame at `body` in the palm frame of `palm`.
    pub fn moved_to(&self, palm: &Pose, body: Pose2) -> Self {
        let (ps, pc) = palm.yaw.to_radians().sin_cos();
        Self {
            x_mm: palm.x + pc * body.x - ps * body.y,
            y_mm: palm.y + ps * body.x + pc * body.y,
            yaw_deg: palm.yaw + body.yaw_deg,
            ..*self
        }
    }
}

/// The state of the world that does not change during a run.
#[derive(Debug, Clone)]
pub struct World {
    /// Height of the table top, robot base frame, mm.
    pub table_z_mm: f64,
    /// The object, if any (change it with [`World::place`]).
    object: Option<PlacedObject>,
    /// How far the object's bottom is above the table, mm (0: standing on it).
    lift_mm: f64,
    /// The palm skin.
    pub skin: SkinModel,
    renderer: Renderer,
    field: IndentationField,
    /// Palm x, y, yaw and the highest point of object-minus-skin there, relative to the top:
    /// it does not change as the palm moves straight up or down.
    reach_cache: Option<([f64; 3], f64)>,
    /// What `field` was last computed for — palm x, y, yaw, the object's top in the palm
    /// frame and the object's x, y, yaw — and the indentation it gave: a palm holding the
    /// object still sees the same field frame after frame.
    field_cache: Option<([f64; 7], f64)>,
}

/// What one frame of the world looked like from the inside: sim-only truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Largest interpenetration of object and undeformed skin, mm (negative: the gap).
    pub indentation_mm: f64,
    /// The object's feature pose in the palm frame, if there is an object.
    pub relative_pose: Option<Pose2>,
}

impl World {
    /// A world with this table, object, skin and camera (the nominal sensor); all noise
    /// drawn from `seed`.
    pub fn new(
        table_z_mm: f64,
        object: Option<PlacedObject>,
        skin: SkinModel,
        camera: CameraModel,
        seed: u64,
    ) -> Result<Self, RenderError> {
        Self::for_sensor(table_z_mm, object, (skin, camera, None), seed)
    }

    /// A world with this table and object, seen by the physical sensor that `instance`
    /// draws from `skin` and `camera` (the nominal one for `None`); all noise drawn from
    /// `seed`.
    pub fn for_sensor(
        table_z_mm: f64,
        object: Option<PlacedObject>,
        (skin, camera, instance): (SkinModel, CameraModel, Option<&SensorInstance>),
        seed: u64,
    ) -> Result<Self, RenderError> {
        Ok(Self {
            table_z_mm,
            object,
            lift_mm: 0.0,
            skin,
            renderer: Renderer::for_sensor(camera, skin, instance, seed)?,
            field: IndentationField::default(),
            reach_cache: None,
            field_cache: None,
        })
    }

    /// The object on the table, if any.
    pub fn object(&self) -> Option<PlacedObject> {
        self.object
    }

    /// Puts `object` on the table in place of whatever was there.
    pub fn place(&mut self, object: Option<PlacedObject>) {
        self.hold_at(object, 0.0);
    }

    /// Puts `object` with its bottom `lift_mm` above the table (carried by the hand).
    pub fn hold_at(&mut self, object: Option<PlacedObject>, lift_mm: f64) {
        self.object = object;
        self.lift_mm = lift_mm.max(0.0);
        self.reach_cache = None;
    }

    /// How far the object's bottom is above the table, mm.
    pub fn lift_mm(&self) -> f64 {
        self.lift_mm
    }

    /// Restarts the sensor noise and lighting drift from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.renderer.reseed(seed);
    }

    /// Starts the world's time 0 `session_s` s into its sensor's session (a drawn sensor's
    /// creep; [`Renderer::start_session_at`]).
    pub fn start_session_at(&mut self, session_s: f64) {
        self.renderer.start_session_at(session_s);
    }

    /// Wears the skin: `fraction` of its pins (drawn from `seed`) stop showing.
    pub fn lose_pins(&mut self, fraction: f64, seed: u64) {
        self.renderer.lose_pins(fraction, seed);
    }

    /// The renderer (camera model, disc size).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// Computes the contact for a palm at `palm` (robot base frame) without rendering.
    pub fn contact(&mut self, palm: &Pose) -> Contact {
        let Some(obj) = self.object else {
            self.field_cache = None;
            self.field
                .compute(&self.skin, f64::NEG_INFINITY, |_, _| None);
            return Contact {
                indentation_mm: f64::NEG_INFINITY,
                relative_pose: None,
            };
        };
        let spec = obj.spec();
        let top = self.table_z_mm + self.lift_mm + spec.height_mm() - palm.z;
        let (ps, pc) = palm.yaw.to_radians().sin_cos();
        let (os, oc) = obj.yaw_deg.to_radians().sin_cos();
        // Palm-frame point → world → body frame → top height in the palm frame (at most `top`:
        // every top surface lies at or below its highest point).
        let height = |x: f64, y: f64| {
            let wx = palm.x + pc * x - ps * y - obj.x_mm;
            let wy = palm.y + ps * x + pc * y - obj.y_mm;
            spec.surface_height(oc * wx + os * wy, -os * wx + oc * wy)
                .map(|h| top + h)
        };
        // Indentation is `top + reach`, where `reach` depends only on x, y and yaw; while the
        // palm is clear of the object there is no field to compute.
        let key = [palm.x, palm.y, palm.yaw];
        let full_key = [
            palm.x,
            palm.y,
            palm.yaw,
            top,
            obj.x_mm,
            obj.y_mm,
            obj.yaw_deg,
        ];
        let indentation_mm = match (self.reach_cache, self.field_cache) {
            (Some((k, reach)), _) if k == key && top + reach <= 0.0 => {
                self.field.clear();
                self.field_cache = None;
                top + reach
            }
            (_, Some((k, deepest))) if k == full_key => deepest,
            _ => {
                let deepest = self.field.compute(&self.skin, top, height);
                self.reach_cache = Some((key, deepest - top));
                self.field_cache = Some((full_key, deepest));
                deepest
            }
        };
        let body = obj.body_in_palm(palm);
        Contact {
            indentation_mm,
            relative_pose: Some(spec.feature_from_body(body)),
        }
    }

    /// Renders the palm camera's frame for a palm at `palm` at time `time_s` into `out`, and
    /// returns the truth about that frame.
    pub fn render(&mut self, palm: &Pose, time_s: f64, out: &mut GrayImage) -> Contact {
        let contact = self.contact(palm);
        self.renderer.render(&self.field, time_s, out);
        contact
    }

    /// The palm height (robot base frame, mm) at which a palm at `palm`'s x, y and yaw indents
    /// the object by exactly `depth_mm`; `None` if the object is not under the skin there.
    pub fn palm_z_for_depth(&mut self, palm: &Pose, depth_mm: f64) -> Option<f64> {
        // Interpenetration falls one for one as the palm rises, so one evaluation suffices.
        let probe = Pose { z: 0.0, ..*palm };
        let d0 = self.contact(&probe).indentation_mm;
        d0.is_finite().then_some(d0 - depth_mm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::Family;

    fn world(object: Option<PlacedObject>) -> World {
        World::new(
            -100.0,
            object,
            SkinModel::default(),
            CameraModel::with_resolution(128, 128),
            1,
        )
        .unwrap()
    }

    #[test]
    fn depth_is_linear_in_palm_height_and_relative_pose_is_recovered() {
        let spec = ObjectSpec::new(Family::Ellipsoid, 70.0).unwrap();
        let palm = Pose::new(300.0, 20.0, 0.0, 25.0);
        let want = Pose2 {
            x: 4.0,
            y: -6.0,
            yaw_deg: 40.0,
        };
        let obj = PlacedObject::with_feature_at(spec, &palm, want);
        let mut w = world(Some(obj));
        let z = w.palm_z_for_depth(&palm, 3.0).unwrap();
        let c = w.contact(&Pose { z, ..palm });
        assert!((c.indentation_mm - 3.0).abs() < 1e-9);
        let got = c.relative_pose.unwrap();
        assert!((got.x - want.x).abs() < 1e-9 && (got.y - want.y).abs() < 1e-9);
        assert!((got.yaw_deg - want.yaw_deg).abs() < 1e-9);
        let c = w.contact(&Pose { z: z + 5.0, ..palm });
        assert!((c.indentation_mm + 2.0).abs() < 1e-9);
    }

    #[test]
    fn edge_feature_round_trips_through_the_world() {
        let spec = ObjectSpec::new(Family::Cuboid, 60.0).unwrap();
        let palm = Pose::new(280.0, -10.0, 0.0, -70.0);
        let want = Pose2 {
            x: -5.0,
            y: 0.0,
            yaw_deg: 130.0,
        };
        let mut w = world(Some(PlacedObject::with_feature_at(spec, &palm, want)));
        let got = w.contact(&palm).relative_pose.unwrap();
        assert!((got.x - want.x).abs() < 1e-9, "{got:?}");
        assert!((got.yaw_deg - want.yaw_deg).abs() < 1e-9, "{got:?}");
    }

    /// Renders `poses` in turn (object moved to `objects[k]` before frame k) and returns the
    /// last frame.
    fn last_frame(poses: &[Pose], objects: &[PlacedObject]) -> GrayImage {
        let mut w = world(Some(objects[0]));
        let mut frame = GrayImage::new(1, 1);
        for (k, palm) in poses.iter().enumerate() {
            w.hold_at(Some(objects[k]), 0.0);
            w.render(palm, k as f64 / 30.0, &mut frame);
        }
        frame
    }

    #[test]
    fn kept_fields_and_pins_give_the_frames_a_fresh_computation_gives() {
        let spec = ObjectSpec::new(Family::Ellipsoid, 70.0).unwrap();
        let palm = Pose::new(300.0, 0.0, 0.0, 10.0);
        let feature = Pose2 {
            x: 3.0,
            y: -2.0,
            yaw_deg: 30.0,
        };
        let obj = PlacedObject::with_feature_at(spec, &palm, feature);
        let z = world(Some(obj)).palm_z_for_depth(&palm, 2.0).unwrap();
        let (pressed, deeper, clear) = (
            Pose { z, ..palm },
            Pose { z: z - 1.0, ..palm },
            Pose { z: z + 5.0, ..palm },
        );
        let moved = PlacedObject {
            x_mm: obj.x_mm + 2.0,
            ..obj
        };
        // the same palm and object twice (kept) against another pose before (computed anew)
        let kept = last_frame(&[pressed, pressed], &[obj, obj]);
        assert_eq!(kept, last_frame(&[deeper, pressed], &[obj, obj]));
        assert_eq!(kept, last_frame(&[clear, pressed], &[obj, obj]));
        // the object moving under a still palm changes the frame
        let slipped = last_frame(&[pressed, pressed], &[obj, moved]);
        assert_eq!(slipped, last_frame(&[deeper, pressed], &[obj, moved]));
        assert_ne!(slipped, kept);
        // clear of the object after a contact: the free skin again
        let free = last_frame(&[clear, clear], &[obj, obj]);
        assert_eq!(free, last_frame(&[pressed, clear], &[obj, obj]));
    }
}
