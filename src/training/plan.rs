//! The first two steps of training a model set: check the options against each other, then
//! plan what is trained — the table, each sample's shape and class (under every mirror), the
//! targets of each class, the shared networks, and the folders networks may be reused from.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use tacpalm_perception::card::{ModelCard, NetworkCard};
use tacpalm_perception::dataset::{Dataset, PoseAxis, Table};
use tacpalm_perception::mirror::{Mirror, mirrored_sample};
use tacpalm_perception::model_sets::{
    Class, MagnitudeEncoding, ModelSet, Shape, Target, YawEncoding,
};
use tacpalm_perception::train::TrainOptions;
use tacpalm_sensor::preprocess::Preprocessing;

use super::borrow::{borrowed_classifier, regressor_source};
use super::{ModelSetName, TrainArgs, fingerprint, five_channels, shared, wanted_regressors};

/// What [`validate`] found: the targets asked for and the edges' sign margin.
pub(super) struct Checked {
    /// The pose axes the regressors learn (`--targets`).
    pub axes: Vec<PoseAxis>,
    /// The edge classes' sign margin, degrees (`--edge-sign-margin`, or `--sign-margin`).
    pub edge_sign_margin: f64,
}

/// Step 1: the options that contradict each other are refused, with what to change.
pub(super) fn validate(args: &TrainArgs) -> Result<Checked> {
    let axes = parse_axes(&args.targets)?;
    refuse_unlearned_axes(args.set_name().set(), &axes)?;
    if args.mirror_augment
        && let Some(axis) = axes
            .iter()
            .find(|a| matches!(a, PoseAxis::Rx | PoseAxis::Ry))
    {
        bail!(
            "--mirror-augment maps x, y, z and Rz only, not {}; drop it or the target",
            axis.column()
        );
    }
    if args.yaw_encoding != YawEncoding::SinCos && args.set_name() == ModelSetName::M3 {
        bail!(
            "--yaw-encoding applies to M1 and M2: M3's regressors learn |yaw|, its sign from \
             the class; drop it (or see --magnitude-encoding)"
        );
    }
    if args.magnitude_encoding != MagnitudeEncoding::Number && args.set_name() != ModelSetName::M3 {
        bail!(
            "--magnitude-encoding applies to M3, whose classes learn |yaw|: M1's and M2's learn \
             a signed yaw (see --yaw-encoding); drop it"
        );
    }
    if args.classifier_from.is_some() && !wanted(args, "classifier") {
        bail!(
            "--classifier-from takes the classifier, which --networks leaves out; add \
             `classifier` to --networks or drop --classifier-from"
        );
    }
    if !args.regressors_from.is_empty() && !wanted_regressors(args) {
        bail!(
            "--regressors-from takes regressors, which --networks leaves out (it names only \
             the classifier); drop --regressors-from or name a regressor in --networks"
        );
    }
    let edge_sign_margin = args.edge_sign_margin.unwrap_or(args.sign_margin);
    for (flag, margin) in [
        ("--sign-margin", args.sign_margin),
        ("--edge-sign-margin", edge_sign_margin),
    ] {
        if !(0.0..=45.0).contains(&margin) {
            bail!("{flag} must be between 0 and 45 degrees, got {margin}");
        }
    }
    Ok(Checked {
        axes,
        edge_sign_margin,
    })
}

/// The axes `--targets` names, each once.
pub(super) fn parse_axes(targets: &[String]) -> Result<Vec<PoseAxis>> {
    let mut axes: Vec<PoseAxis> = Vec::new();
    for t in targets {
        let axis = PoseAxis::parse(t)?;
        if axes.contains(&axis) {
            bail!("--targets names {} twice; name it once", axis.column());
        }
        axes.push(axis);
    }
    Ok(axes)
}

/// Every axis of `--targets` must be one some class of `set` learns: none is dropped in
/// silence.
fn refuse_unlearned_axes(set: ModelSet, axes: &[PoseAxis]) -> Result<()> {
    let learned = |axis: &PoseAxis| {
        set.classes()
            .iter()
            .any(|class| class.targets.iter().any(|t| t.axis() == *axis))
    };
    if let Some(axis) = axes.iter().find(|a| !learned(a)) {
        let names: Vec<&str> = PoseAxis::ALL
            .iter()
            .filter(|a| learned(a))
            .map(|a| a.column())
            .collect();
        bail!(
            "--targets names {}, which no class of {set:?} learns (its classes learn {}); drop \
             it from --targets",
            axis.column(),
            names.join(", ")
        );
    }
    Ok(())
}

/// Every axis of `--targets` must be a column of the table, and vary over it: a target the
/// data lacks, or that has one value in every row, teaches nothing.
pub(super) fn refuse_missing_or_constant_axes(table: &Table, axes: &[PoseAxis]) -> Result<()> {
    let file = table.source.display();
    for &axis in axes {
        if !table.axes.contains(&axis) {
            bail!(
                "--targets names {}, but {file} has no such column ({} or {}); drop it from \
                 --targets",
                axis.column(),
                axis.column(),
                axis.numbered_column()
            );
        }
        let mut values = table.samples.iter().filter_map(|s| s.get(axis));
        if let Some(first) = values.next()
            && values.all(|v| v == first)
        {
            bail!(
                "--targets names {}, which is {first} in every row of {file}: there is nothing \
                 to learn; drop it from --targets",
                axis.column()
            );
        }
    }
    Ok(())
}

/// Whether `--networks` asks for network `name` (none named: every one).
pub(super) fn wanted(args: &TrainArgs, name: &str) -> bool {
    args.networks.is_empty() || args.networks.iter().any(|n| n == name)
}

/// A shared network's kind (`true`: the edge classes) and its heads.
pub(super) type SharedKind = (bool, Vec<shared::Head<'static>>);

/// Step 2: everything the fit step trains, decided before any network is.
pub(super) struct Plan<'a> {
    /// The options.
    pub args: &'a TrainArgs,
    /// The edge classes' sign margin, degrees.
    pub edge_sign_margin: f64,
    /// The training table (at most `--per-object` samples per object).
    pub table: Table,
    /// The model set trained.
    pub set: ModelSet,
    /// The table's fingerprint ([`fingerprint`]).
    pub fingerprint: String,
    /// Input sides, pixels: the classifier's and the edge regressors'.
    pub classifier_px: usize,
    /// The edge regressors' input side, pixels.
    pub edge_px: usize,
    /// The classifier taken from `--classifier-from`, with its weights.
    pub borrowed: Option<(NetworkCard, PathBuf)>,
    /// The scene's preprocessing of raw frames.
    pub scene_pre: Preprocessing,
    /// The input sides frames are loaded at, pixels.
    pub sizes: Vec<usize>,
    /// Each sample's shape.
    pub shapes: Vec<Shape>,
    /// Each sample's class.
    pub classes: Vec<usize>,
    /// The training options of the regressors.
    pub options: TrainOptions,
    /// The classifier's (its own epoch limit).
    pub classifier_options: TrainOptions,
    /// The mirrors a network sees its batches through (the frames as they are first).
    pub mirrors: &'static [Mirror],
    /// Each sample's class with its frame seen through each of `mirrors` (a mirror may move
    /// a frame into another class: M3's yaw signs).
    pub mirrored_classes: Vec<Vec<usize>>,
    /// Convolution widths: the surface regressors'.
    pub channels: [usize; 5],
    /// The edge regressors'.
    pub edge_channels: [usize; 5],
    /// The classifier's.
    pub classifier_channels: [usize; 5],
    /// The model set's folder.
    pub dir: PathBuf,
    /// The target columns learned.
    pub targets_learned: Vec<String>,
    /// The model sets of `--regressors-from`, checked against this training.
    pub sources: Vec<(PathBuf, ModelCard)>,
    /// The targets asked for of each class, encoded; `None`: too few samples or no target.
    pub class_targets: Vec<Option<Vec<Target>>>,
    /// With `--shared-trunk`, the surface classes' heads on one network and the edge
    /// classes' on another (a kind with one class keeps its own network).
    pub shared_kinds: Vec<SharedKind>,
}

impl<'a> Plan<'a> {
    /// Plans the training `args` ask for.
    pub fn new(args: &'a TrainArgs, checked: Checked) -> Result<Self> {
        let table = training_table(args)?;
        let set = args.set_name().set();
        let fingerprint = fingerprint(&table.source)?;
        let classifier_px = args.classifier_input.unwrap_or(args.input);
        let edge_px = args.edge_input.unwrap_or(args.input);
        let borrowed = match &args.classifier_from {
            Some(from) => Some(borrowed_classifier(
                from,
                set,
                &table,
                &fingerprint,
                classifier_px,
            )?),
            None => None,
        };
        let scene_pre = crate::scene::Scene::load(&args.scene)?.sensor.preprocessing;
        let mut sizes = match wanted_regressors(args) {
            true => vec![args.input, edge_px],
            false => Vec::new(),
        };
        if borrowed.is_none() && wanted(args, "classifier") {
            sizes.push(classifier_px);
        }
        sizes.sort_unstable();
        sizes.dedup();
        let (shapes, classes) = labels(&table, set)?;
        refuse_missing_or_constant_axes(&table, &checked.axes)?;
        let options = args.train_options();
        let mirrors: &'static [Mirror] = if args.mirror_augment {
            &Mirror::ALL
        } else {
            &[Mirror::None]
        };
        let channels = five_channels(&args.channels, "--channels")?;
        let dir = args
            .out
            .join(format!("{:?}", args.set_name()).to_lowercase());
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let targets_learned: Vec<String> = checked
            .axes
            .iter()
            .map(|a| a.column().to_string())
            .collect();
        let sources = args
            .regressors_from
            .iter()
            .map(|from| {
                let n = table.samples.len();
                let source = regressor_source(from, &options, &targets_learned, &fingerprint, n)?;
                Ok((from.clone(), source))
            })
            .collect::<Result<_>>()?;
        let mut plan = Self {
            args,
            edge_sign_margin: checked.edge_sign_margin,
            mirrored_classes: Vec::new(),
            class_targets: class_targets(args, set, &classes, &checked.axes),
            shared_kinds: Vec::new(),
            table,
            set,
            fingerprint,
            classifier_px,
            edge_px,
            borrowed,
            scene_pre,
            sizes,
            shapes,
            classes,
            options,
            classifier_options: TrainOptions {
                epochs: args.classifier_epochs.unwrap_or(args.epochs),
                ..options
            },
            mirrors,
            channels,
            edge_channels: match &args.edge_channels {
                Some(c) => five_channels(c, "--edge-channels")?,
                None => channels,
            },
            classifier_channels: match &args.classifier_channels {
                Some(c) => five_channels(c, "--classifier-channels")?,
                None => channels,
            },
            dir,
            targets_learned,
            sources,
        };
        plan.mirrored_classes = plan.mirrored_classes();
        plan.shared_kinds = plan.shared_kinds();
        plan.check_networks()?;
        Ok(plan)
    }

    /// Sample `i` as seen through mirror `m`.
    pub fn mirrored(&self, m: Mirror, i: usize) -> tacpalm_perception::dataset::Sample {
        let sample = &self.table.samples[i];
        mirrored_sample(m, sample, self.shapes[i] == Shape::Edge)
    }

    fn mirrored_classes(&self) -> Vec<Vec<usize>> {
        self.mirrors
            .iter()
            .map(|&m| {
                (0..self.classes.len())
                    .map(|i| {
                        let yaw = self.mirrored(m, i).get(PoseAxis::Rz).unwrap_or(0.0);
                        self.set.class_of(self.shapes[i], yaw)
                    })
                    .collect()
            })
            .collect()
    }

    /// The sign margin of `class`, degrees.
    pub fn margin_of(&self, class: &Class) -> f64 {
        match class.is_edge() {
            true => self.edge_sign_margin,
            false => self.args.sign_margin,
        }
    }

    fn shared_kinds(&self) -> Vec<SharedKind> {
        let set = self.set;
        [false, true]
            .into_iter()
            .filter(|_| self.args.shared_trunk)
            .map(|edge| {
                let heads: Vec<shared::Head<'static>> = set
                    .classes()
                    .iter()
                    .enumerate()
                    .filter(|(_, class)| class.is_edge() == edge)
                    .filter_map(|(ci, class)| {
                        Some(shared::Head {
                            ci,
                            class,
                            targets: self.class_targets[ci].clone()?,
                            margin_deg: self.margin_of(class),
                        })
                    })
                    .collect();
                (edge, heads)
            })
            .filter(|(_, heads)| heads.len() >= 2)
            .collect()
    }

    /// Whether class `ci` has a head on a shared network.
    pub fn in_shared(&self, ci: usize) -> bool {
        let mut heads = self.shared_kinds.iter().flat_map(|(_, heads)| heads);
        heads.any(|h| h.ci == ci)
    }

    /// `--networks` may name only networks this training has.
    fn check_networks(&self) -> Result<()> {
        let classes = self.set.classes();
        let trains: Vec<&str> = std::iter::once("classifier")
            .chain(self.shared_kinds.iter().map(|(edge, _)| shared_name(*edge)))
            .chain(
                (0..classes.len())
                    .filter(|&ci| self.class_targets[ci].is_some() && !self.in_shared(ci))
                    .map(|ci| classes[ci].name),
            )
            .collect();
        let args = self.args;
        if let Some(unknown) = args.networks.iter().find(|n| !trains.contains(&n.as_str())) {
            bail!(
                "--networks names '{unknown}', which is none of the networks {:?} trains here: {}",
                args.set_name(),
                trains.join(", ")
            );
        }
        Ok(())
    }
}

/// The name of a shared network: the edge classes' or the surface classes'.
pub(super) fn shared_name(edge: bool) -> &'static str {
    if edge { "edges" } else { "surfaces" }
}

/// The dataset's training table, at most `--per-object` samples of each object.
pub(super) fn training_table(args: &TrainArgs) -> Result<Table> {
    let mut table = match Dataset::open(&args.data)? {
        Dataset::Single(t) => t,
        Dataset::Split { train, .. } => train,
    };
    if let Some(limit) = args.per_object {
        let mut seen: std::collections::HashMap<String, usize> = Default::default();
        table.samples.retain(|s| {
            let n = seen.entry(s.label.clone()).or_default();
            *n += 1;
            *n <= limit
        });
    }
    if table.samples.is_empty() {
        bail!("{} has no samples", table.source.display());
    }
    Ok(table)
}

/// Each sample's shape (from its label) and class in `set`.
fn labels(table: &Table, set: ModelSet) -> Result<(Vec<Shape>, Vec<usize>)> {
    let shapes: Vec<Shape> = table
        .samples
        .iter()
        .map(|s| {
            Shape::from_label(&s.label).with_context(|| match s.label.is_empty() {
                true => format!(
                    "{}: {} names no object: {set:?} needs each frame's shape; for a dataset of \
                     one shape leave out --model-set (or give --model-set single)",
                    table.source.display(),
                    s.image.display()
                ),
                false => format!(
                    "{}: label '{}' names no known shape (hemisphere, ellipsoid, \
                     lateral-cylinder, curved-edge, cuboid)",
                    table.source.display(),
                    s.label
                ),
            })
        })
        .collect::<Result<_>>()?;
    let classes = table
        .samples
        .iter()
        .zip(&shapes)
        .map(|(s, &shape)| set.class_of(shape, s.get(PoseAxis::Rz).unwrap_or(0.0)))
        .collect();
    Ok((shapes, classes))
}

/// The targets asked for (`axes`) of each class of `set`, encoded; `None` where the class has
/// fewer than 4 samples or none of the targets.
fn class_targets(
    args: &TrainArgs,
    set: ModelSet,
    classes: &[usize],
    axes: &[PoseAxis],
) -> Vec<Option<Vec<Target>>> {
    set.classes()
        .iter()
        .enumerate()
        .map(|(ci, class)| {
            let members = classes.iter().filter(|&&c| c == ci).count();
            let targets: Vec<Target> = class
                .targets
                .iter()
                .filter(|t| axes.contains(&t.axis()))
                .map(|t| {
                    t.encoded(args.yaw_encoding)
                        .with_magnitude(args.magnitude_encoding)
                })
                .collect();
            if members < 4 || targets.is_empty() {
                tracing::warn!(
                    class = class.name,
                    samples = members,
                    "not enough samples or no targets; no regressor trained"
                );
                return None;
            }
            Some(targets)
        })
        .collect()
}
