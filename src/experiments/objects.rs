//! The objects the grasp experiments handle: the paper's held-out printed test objects and a
//! few everyday-like objects of the same shape families but their own masses (paper Fig. 13:
//! an egg, a glass bottle, …). Masses of the everyday ones are typical values, stated here.

use anyhow::{Context, Result};
use tacpalm_sim::objects::{Family, ObjectSpec};

/// An object for a grasp trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialObject {
    /// Its name in the outputs (`family-size` for printed objects).
    pub name: String,
    /// Its shape.
    pub spec: ObjectSpec,
    /// Its mass, g.
    pub mass_g: f64,
}

impl TrialObject {
    /// A printed object (mass from its volume and the print density).
    pub fn printed(spec: ObjectSpec) -> Self {
        Self {
            name: spec.name(),
            spec,
            mass_g: spec.mass_g(),
        }
    }

    /// The everyday-like objects: a hen's egg (57 mm, 58 g), a small glass jar touched at its
    /// rim (70 mm across, 160 g) and a biscuit box (50 mm wide, 60 g).
    pub fn everyday() -> Vec<Self> {
        [
            ("egg", Family::Ellipsoid, 57.0, 58.0),
            ("glass-jar", Family::CurvedEdge, 70.0, 160.0),
            ("biscuit-box", Family::Cuboid, 50.0, 60.0),
        ]
        .into_iter()
        .map(|(name, family, size_mm, mass_g)| Self {
            name: name.to_string(),
            spec: ObjectSpec { family, size_mm },
            mass_g,
        })
        .collect()
    }

    /// The object called `name` in `known`, or a printed `family-size` object.
    pub fn named(name: &str, known: &[TrialObject]) -> Result<Self> {
        if let Some(o) = known.iter().find(|o| o.name == name) {
            return Ok(o.clone());
        }
        let spec = ObjectSpec::from_name(name).with_context(|| {
            let names: Vec<&str> = known.iter().map(|o| o.name.as_str()).collect();
            format!(
                "--objects: `{name}` is neither a known object ({}) nor `family-size`",
                names.join(", ")
            )
        })?;
        Ok(Self::printed(spec))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn everyday_objects_have_their_own_masses_and_names_resolve() {
        let all = TrialObject::everyday();
        assert_eq!(TrialObject::named("egg", &all).unwrap().mass_g, 58.0);
        let printed = TrialObject::named("hemisphere-45", &all).unwrap();
        assert!((printed.mass_g - printed.spec.mass_g()).abs() < 1e-12);
        let err = TrialObject::named("teapot", &all).unwrap_err();
        assert!(format!("{err:#}").contains("glass-jar"), "{err:#}");
    }
}
