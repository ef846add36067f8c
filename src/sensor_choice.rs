//! Which physical sensor a command runs on: `--sensor SEED` draws one from the scene's skin
//! and camera ([`tacpalm_sim::instance`]), and every output names it. Without the option a
//! scene runs on the sensor it states (`world: Sim((instance: …))`), or the nominal one.

use tacpalm_sim::SimConfig;
use tacpalm_sim::instance::SensorInstance;

use crate::scene::{Scene, WorldConfig};

/// The `--sensor` option, flattened into the options of every command that renders frames.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct SensorArg {
    /// Run on the physical sensor drawn from this seed: pins off the grid, the lens off the
    /// axis, uneven lighting, creep (the scene's `instance` strengths, or the defaults; see
    /// docs/sim-model.md). Absent: the scene's own sensor (the nominal one unless it states
    /// an `instance`).
    #[arg(long, value_name = "SEED")]
    pub sensor: Option<u64>,
}

impl SensorArg {
    /// `sim` on the chosen sensor.
    pub fn apply_to_sim(&self, sim: &mut SimConfig) {
        if let Some(seed) = self.sensor {
            let strengths = sim.instance.unwrap_or_default();
            sim.instance = Some(SensorInstance { seed, ..strengths });
        }
    }

    /// Refuses the option for a scene on a robot, which has its own camera.
    pub fn refuse_on_robot(&self) -> anyhow::Result<()> {
        match self.sensor {
            Some(seed) => anyhow::bail!(
                "--sensor {seed} draws a synthetic sensor, but this scene runs on a robot with its own palm camera; leave --sensor out"
            ),
            None => Ok(()),
        }
    }

    /// `scene` on the chosen sensor (a scene on a robot keeps the robot's camera).
    pub fn apply(&self, mut scene: Scene) -> Scene {
        if let WorldConfig::Sim(sim) = &mut scene.world {
            self.apply_to_sim(sim);
        }
        scene
    }
}

/// One sensor of a list (`collect --sensors nominal,4,5`): the nominal one or one drawn from a
/// seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorPick(pub Option<u64>);

impl std::str::FromStr for SensorPick {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "nominal" => Ok(Self(None)),
            seed => seed.parse().map(|n| Self(Some(n))).map_err(|_| {
                format!("`{seed}` is neither `nominal` nor a sensor seed (a whole number ≥ 0)")
            }),
        }
    }
}

impl SensorPick {
    /// `sim` on this sensor (the nominal one: no instance at all).
    pub fn apply_to_sim(&self, sim: &mut SimConfig) {
        match self.0 {
            None => sim.instance = None,
            seed => SensorArg { sensor: seed }.apply_to_sim(sim),
        }
    }
}

/// The name of frames rendered by `sims` in turn (one sensor: its own name).
pub fn sensors_name(sims: &[SimConfig]) -> String {
    match sims {
        [one] => one.sensor_name(),
        many => format!(
            "{} in turn (frame k of each object on the (k mod {})-th)",
            many.iter()
                .map(SimConfig::sensor_name)
                .collect::<Vec<_>>()
                .join(", "),
            many.len()
        ),
    }
}

/// The name of the sensor `scene` renders with, for outputs (`nominal sensor`, `drawn
/// sensor 2`, or `the robot's camera`).
pub fn scene_sensor_name(scene: &Scene) -> String {
    match &scene.world {
        WorldConfig::Sim(sim) => sim.sensor_name(),
        WorldConfig::Mg400(_) => "the robot's palm camera".to_owned(),
        WorldConfig::Folder(_) => "recorded frames".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_option_draws_a_sensor_and_keeps_the_scenes_strengths() {
        let mut sim = SimConfig::default();
        SensorArg::default().apply_to_sim(&mut sim);
        assert_eq!(
            (sim.instance, sim.sensor_name().as_str()),
            (None, "nominal sensor")
        );
        sim.instance = Some(SensorInstance {
            pin_jitter_mm: 0.3,
            ..SensorInstance::drawn(7)
        });
        SensorArg { sensor: Some(2) }.apply_to_sim(&mut sim);
        let drawn = sim.instance.expect("a drawn sensor");
        assert_eq!((drawn.seed, drawn.pin_jitter_mm), (2, 0.3));
        assert_eq!(sim.sensor_name(), "drawn sensor 2");
    }

    #[test]
    fn a_sensor_list_names_each_sensor_and_refuses_what_is_not_one() {
        let picks: Vec<SensorPick> = ["nominal", "4", " 5"]
            .iter()
            .map(|s| s.parse().expect("a sensor"))
            .collect();
        assert_eq!(
            picks,
            [SensorPick(None), SensorPick(Some(4)), SensorPick(Some(5))]
        );
        let sims: Vec<SimConfig> = picks
            .iter()
            .map(|p| {
                let mut sim = SimConfig {
                    instance: Some(SensorInstance::drawn(9)),
                    ..SimConfig::default()
                };
                p.apply_to_sim(&mut sim);
                sim
            })
            .collect();
        assert_eq!(
            sensors_name(&sims),
            "nominal sensor, drawn sensor 4, drawn sensor 5 in turn (frame k of each object on \
             the (k mod 3)-th)"
        );
        assert_eq!(sensors_name(&sims[1..2]), "drawn sensor 4");
        let err = "B".parse::<SensorPick>().expect_err("not a sensor");
        assert!(
            err.contains("`B` is neither `nominal` nor a sensor seed"),
            "{err}"
        );
    }
}
