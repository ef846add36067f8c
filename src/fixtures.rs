//! Fixture files: where each object stands in the robot's base frame (its family, size, pose
//! on the table and the height of its top, as the user measured them: the paper's 3D-printed
//! stands), for collecting and calibrating on the robot. The synthetic world reads the same
//! file, so a robot scene with `frames: Sim(…)` puts the same objects where the fixture says.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use tacpalm_core::Pose;
use tacpalm_sim::objects::{Family, ObjectSpec, Pose2, Split};
use tacpalm_sim::{PlacedObject, SimConfig};

/// A fixture file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fixtures {
    /// The objects, in the order they are collected.
    pub objects: Vec<Fixture>,
}

/// One object on its stand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fixture {
    /// Its family.
    pub family: Family,
    /// Its size, mm (as the objects file names it).
    pub size_mm: f64,
    /// Its body frame's origin (the top's centre; for edged tops the top face's centre), robot
    /// base frame x, mm.
    pub x_mm: f64,
    /// The same, y, mm.
    pub y_mm: f64,
    /// Its body frame's yaw, degrees.
    pub yaw_deg: f64,
    /// The height of its top, robot base frame z, mm.
    pub top_z_mm: f64,
    /// Training or test object.
    pub split: Split,
}

impl Fixture {
    /// Its shape.
    pub fn spec(&self) -> ObjectSpec {
        ObjectSpec {
            family: self.family,
            size_mm: self.size_mm,
        }
    }

    /// Its name, `family-size`.
    pub fn name(&self) -> String {
        self.spec().name()
    }

    /// The object where the fixture puts it.
    pub fn placed(&self) -> PlacedObject {
        PlacedObject {
            family: self.family,
            size_mm: self.size_mm,
            x_mm: self.x_mm,
            y_mm: self.y_mm,
            yaw_deg: self.yaw_deg,
            mass_g: None,
        }
    }

    /// The palm pose (robot base frame) from which the object's feature has the relative
    /// pose `feature` (palm frame), at height `z_mm`: the palm turned so that the feature's
    /// yaw is `feature.yaw_deg`, and moved so that the body lies where the feature puts it.
    pub fn palm_for(&self, feature: Pose2, z_mm: f64) -> Pose {
        let body = self.spec().body_from_feature(feature);
        let yaw = self.yaw_deg - body.yaw_deg;
        let (s, c) = yaw.to_radians().sin_cos();
        Pose {
            x: self.x_mm - (c * body.x - s * body.y),
            y: self.y_mm - (s * body.x + c * body.y),
            z: z_mm,
            yaw,
        }
    }

    /// `sim` with this object where the fixture puts it, on a table at the height that
    /// gives its top the fixture's height.
    pub fn in_world(&self, sim: &SimConfig) -> SimConfig {
        SimConfig {
            object: Some(self.placed()),
            table_z_mm: self.top_z_mm - self.spec().height_mm(),
            ..sim.clone()
        }
    }
}

impl Fixtures {
    /// Reads and checks a fixture file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read fixture file {}", path.display()))?;
        let fixtures: Fixtures = crate::scene::parse_ron(&text, path)?;
        fixtures
            .validate()
            .with_context(|| format!("fixture file {}", path.display()))?;
        Ok(fixtures)
    }

    /// Every object a real shape placed within the MG400's reach, its top within the arm's
    /// z range; names once each.
    pub fn validate(&self) -> Result<()> {
        if self.objects.is_empty() {
            bail!("it lists no objects");
        }
        for (i, f) in self.objects.iter().enumerate() {
            let at = format!("objects[{i}] ({})", f.name());
            ObjectSpec::new(f.family, f.size_mm).with_context(|| at.clone())?;
            f.placed()
                .validate()
                .map_err(|e| anyhow::anyhow!("{at}: {e}"))?;
            if !(-150.0..=160.0).contains(&f.top_z_mm) {
                bail!(
                    "{at}: top_z_mm {} is outside the MG400's z range [-150, 160] mm",
                    f.top_z_mm
                );
            }
            if self.objects[..i].iter().any(|o| o.name() == f.name()) {
                bail!("{at}: the object is listed twice");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(family: Family, yaw_deg: f64) -> Fixture {
        Fixture {
            family,
            size_mm: 60.0,
            x_mm: 310.0,
            y_mm: -20.0,
            yaw_deg,
            top_z_mm: -62.0,
            split: Split::Train,
        }
    }

    #[test]
    fn the_palm_pose_for_a_feature_sees_that_feature() {
        for family in [Family::Ellipsoid, Family::Cuboid, Family::LateralCylinder] {
            for yaw in [0.0, 35.0, -120.0] {
                let f = fixture(family, yaw);
                let feature = Pose2 {
                    x: if family.is_edged() { 4.0 } else { 3.0 },
                    y: if family.is_edged() { 0.0 } else { -5.0 },
                    yaw_deg: 25.0,
                };
                let palm = f.palm_for(feature, -50.0);
                let seen = f.spec().feature_from_body(f.placed().body_in_palm(&palm));
                assert!(
                    (seen.x - feature.x).abs() < 1e-9,
                    "{family:?} {yaw} {seen:?}"
                );
                assert!(
                    (seen.y - feature.y).abs() < 1e-9,
                    "{family:?} {yaw} {seen:?}"
                );
                assert!((seen.yaw_deg - feature.yaw_deg).abs() < 1e-9, "{seen:?}");
            }
        }
    }

    #[test]
    fn a_fixture_puts_the_top_where_it_says_in_the_synthetic_world() {
        let f = fixture(Family::Ellipsoid, 10.0);
        let sim = f.in_world(&SimConfig::default());
        assert!((sim.table_z_mm + f.spec().height_mm() - f.top_z_mm).abs() < 1e-9);
        assert_eq!(sim.object, Some(f.placed()));
        let bad = Fixtures {
            objects: vec![f, f],
        };
        assert!(format!("{:#}", bad.validate().unwrap_err()).contains("twice"));
        let high = Fixtures {
            objects: vec![Fixture {
                top_z_mm: 400.0,
                ..f
            }],
        };
        assert!(format!("{:#}", high.validate().unwrap_err()).contains("top_z_mm"));
    }
}
