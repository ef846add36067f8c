//! A trained model set ready for inference: the classifier picks the class, that class's
//! regressor estimates the pose (palm frame: mm, degrees). A classifier taken from a finer
//! set (its card's `merged_into`) picks the class whose outputs' probabilities sum highest.
//! Each network reads the frame at its own input size ([`Inputs`]).

use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};
use std::time::SystemTime;

use candle_core::{Device, Tensor};
use image::GrayImage;
use tacpalm_sensor::preprocess::{Preprocessing, Preprocessor, Resize};

use crate::card::{CardError, ModelCard, NetworkCard};
use crate::inputs::Inputs;
use crate::mirror::{self, Mirror};
use crate::model_sets::{Estimate, Target, decode_targets, is_flat_top, merged_class};
use crate::net::TactileNet;
use crate::train::predicted_classes;

/// What the model set says about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseGuess {
    /// Index of the predicted class.
    pub class: usize,
    /// Its name (`sphere`, `edge+`, …).
    pub class_name: &'static str,
    /// The pose, where the class estimates it.
    pub estimate: Estimate,
    /// An edge class whose edge lies outside the perceptual field: a flat top.
    pub flat_top: bool,
}

/// A loaded model set (a clone shares the weights).
#[derive(Clone)]
pub struct PoseModel {
    card: ModelCard,
    /// `None` in a one-shape set: every frame is its one class's.
    classifier: Option<Network>,
    regressors: Vec<Option<Regressor>>,
    /// A resize to each input size the networks take, pixels.
    to_input: Vec<(usize, Preprocessor)>,
    resized: GrayImage,
}

/// A network with the side of the square input it takes, pixels (a clone shares the weights).
#[derive(Clone)]
struct Network {
    net: TactileNet,
    px: usize,
}

/// A class's regressor: its network, the targets it estimates, and where they start among
/// the network's outputs (0 unless the network's trunk is shared with other classes).
#[derive(Clone)]
struct Regressor {
    network: Network,
    targets: Vec<Target>,
    offset: usize,
}

impl PoseModel {
    /// Loads the model set in `dir` (its `model_card.ron` and weights), checking that every
    /// weights file is there and fits its network.
    pub fn load(dir: &Path) -> Result<Self, CardError> {
        let card = ModelCard::load(dir)?;
        let path = dir.join(crate::card::CARD_FILE).display().to_string();
        let invalid = |reason: String| CardError::Invalid {
            path: path.clone(),
            reason,
        };
        let load = |n: &NetworkCard| {
            let net = TactileNet::load(&n.config, &dir.join(&n.file)).map_err(|e| {
                CardError::Weights {
                    path: path.clone(),
                    file: n.file.clone(),
                    reason: e.to_string(),
                }
            })?;
            Ok::<_, CardError>(Network {
                net,
                px: n.config.input_px,
            })
        };
        let classes = card.model_set.classes();
        // A one-shape set has no classifier: every network is a regressor.
        let (classifier, regressor_cards) = match card.model_set.has_classifier() {
            true => {
                let first = checked_classifier(&card).map_err(invalid)?;
                (Some(load(first)?), &card.networks[1..])
            }
            false => (None, &card.networks[..]),
        };
        let mut regressors: Vec<Option<Regressor>> = classes.iter().map(|_| None).collect();
        // Each weights file read once: the heads of a shared network (`head_offset`) share it.
        let mut loaded: Vec<(&NetworkCard, Network)> = Vec::new();
        for n in regressor_cards {
            let Some(ci) = classes.iter().position(|c| c.name == n.name) else {
                return Err(invalid(format!(
                    "{} is not a class of {:?}",
                    n.name, card.model_set
                )));
            };
            // The class's targets its card names, each as it was encoded (`--yaw-encoding`,
            // `--magnitude-encoding`).
            // A one-shape set's network lists its own (with their training ranges).
            let named = |t: Target| n.outputs.contains(&format!("{t:?}")).then_some(t);
            let targets: Vec<Target> = match n.targets.is_empty() {
                true => classes[ci]
                    .targets
                    .iter()
                    .filter_map(|&t| t.written_forms().into_iter().find_map(named))
                    .collect(),
                false => n.targets.clone(),
            };
            let offset = n.head_offset.unwrap_or(0);
            let width: usize = targets.iter().map(|t| t.width()).sum();
            // Checked by the card's validation too; never trusted to index with.
            if offset
                .checked_add(width)
                .is_none_or(|end| end > n.config.outputs)
            {
                return Err(invalid(format!(
                    "{}'s outputs start at {offset} and take {width}, beyond its network's {}",
                    n.name, n.config.outputs
                )));
            }
            let network = match loaded
                .iter()
                .find(|(m, _)| m.file == n.file && m.config == n.config)
            {
                Some((_, network)) => network.clone(),
                None => {
                    let network = load(n)?;
                    loaded.push((n, network.clone()));
                    network
                }
            };
            regressors[ci] = Some(Regressor {
                network,
                targets,
                offset,
            });
        }
        let mut sizes: Vec<usize> = card.networks.iter().map(|n| n.config.input_px).collect();
        sizes.sort_unstable();
        sizes.dedup();
        let to_input = sizes
            .into_iter()
            .map(|px| {
                let side = u32::try_from(px).map_err(|e| invalid(e.to_string()))?;
                let resize = Preprocessor::new(Preprocessing {
                    resize: Some(Resize {
                        width: side,
                        height: side,
                    }),
                    ..Preprocessing::default()
                })
                .map_err(|e| invalid(e.to_string()))?;
                Ok((px, resize))
            })
            .collect::<Result<_, CardError>>()?;
        Ok(Self {
            card,
            classifier,
            regressors,
            to_input,
            resized: GrayImage::new(1, 1),
        })
    }

    /// [`Self::load`], sharing the weights of a set this process loaded from the same folder
    /// before, as long as none of the folder's files has changed size or modification time
    /// since: the experiments build an app per trial from one scene, and reading and checking
    /// the weights each time cost about 1 % of a grasp trial.
    pub fn load_shared(dir: &Path) -> Result<Self, CardError> {
        static LOADED: Mutex<Vec<(PathBuf, FilesStamp, PoseModel)>> = Mutex::new(Vec::new());
        let Some((path, stamp)) = std::fs::canonicalize(dir).ok().zip(files_stamp(dir)) else {
            return Self::load(dir);
        };
        // Held through the load, so that trials starting together read the files once.
        let mut held = LOADED.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((.., model)) = held.iter().find(|(p, s, _)| *p == path && *s == stamp) {
            return Ok(model.clone());
        }
        let model = Self::load(dir)?;
        held.retain(|(p, ..)| *p != path);
        held.push((path, stamp, model.clone()));
        Ok(model)
    }

    /// The card it was loaded from.
    pub fn card(&self) -> &ModelCard {
        &self.card
    }

    /// The input sides the set's networks take, pixels, smallest first: a batch for
    /// [`Self::estimate_batch`] needs its frames at each.
    pub fn input_sizes(&self) -> Vec<usize> {
        self.to_input.iter().map(|(px, _)| *px).collect()
    }

    /// Input side of the classifier, pixels (`None`: a one-shape set has none).
    pub fn classifier_input_px(&self) -> Option<usize> {
        self.classifier.as_ref().map(|c| c.px)
    }

    /// Input side of class `class`'s regressor, pixels (`None`: no regressor).
    pub fn regressor_input_px(&self, class: usize) -> Option<usize> {
        self.regressors.get(class)?.as_ref().map(|r| r.network.px)
    }

    /// Guesses for a batch of frames (f32 in [0, 1], at each of [`Self::input_sizes`]).
    pub fn estimate_batch(&self, frames: &Inputs) -> candle_core::Result<Vec<PoseGuess>> {
        let classes = self.classify(frames)?;
        self.guesses_for(frames, &classes)
    }

    /// The classifier's class for each frame of a batch.
    fn classify(&self, frames: &Inputs) -> candle_core::Result<Vec<usize>> {
        let Some(classifier) = &self.classifier else {
            return Ok(vec![0; frames.len()]);
        };
        let frames = frames.at(classifier.px)?;
        let n = frames.dim(0)?;
        let mut classes = Vec::with_capacity(n);
        let set = self.card.model_set.classes();
        let merged_into = &self.card.networks[0].merged_into;
        for start in (0..n).step_by(256) {
            let len = 256.min(n - start);
            let out = classifier
                .net
                .forward_t(&frames.narrow(0, start, len)?, false)?;
            if merged_into.is_empty() {
                classes.extend(predicted_classes(&out)?.into_iter().map(|c| c as usize));
            } else {
                classes.extend(
                    out.to_vec2::<f32>()?
                        .iter()
                        .map(|row| merged_class(row, merged_into, set.len())),
                );
            }
        }
        Ok(classes)
    }

    /// The guesses for a batch of frames of these classes: each class's regressor on its
    /// frames.
    fn guesses_for(
        &self,
        frames: &Inputs,
        classes: &[usize],
    ) -> candle_core::Result<Vec<PoseGuess>> {
        let set = self.card.model_set.classes();
        let mut guesses: Vec<PoseGuess> = classes
            .iter()
            .map(|&c| PoseGuess {
                class: c,
                class_name: set[c].name,
                estimate: Estimate::default(),
                flat_top: false,
            })
            .collect();
        for (ci, class) in set.iter().enumerate() {
            let members: Vec<usize> = (0..classes.len()).filter(|&i| classes[i] == ci).collect();
            let Some(estimates) = self.regress(ci, frames, &members)? else {
                continue;
            };
            for (&i, estimate) in members.iter().zip(estimates) {
                guesses[i].estimate = estimate;
                guesses[i].flat_top = class.is_edge() && estimate.x_mm.is_some_and(is_flat_top);
            }
        }
        Ok(guesses)
    }

    /// Class `ci`'s regressor on the frames `members` of the batch `frames`: their estimates,
    /// or `None` when the class has no regressor or no member.
    fn regress(
        &self,
        ci: usize,
        frames: &Inputs,
        members: &[usize],
    ) -> candle_core::Result<Option<Vec<Estimate>>> {
        let Some(Regressor {
            network,
            targets,
            offset,
        }) = &self.regressors[ci]
        else {
            return Ok(None);
        };
        if members.is_empty() {
            return Ok(None);
        }
        let frames = frames.at(network.px)?;
        let ids = Tensor::from_vec(
            members.iter().map(|&i| i as u32).collect::<Vec<_>>(),
            members.len(),
            frames.device(),
        )?;
        let picked = frames.index_select(&ids, 0)?;
        let yaw_sign = self.card.model_set.classes()[ci].yaw_sign;
        let mut estimates = Vec::with_capacity(members.len());
        for start in (0..members.len()).step_by(256) {
            let len = 256.min(members.len() - start);
            let outputs = network
                .net
                .forward_t(&picked.narrow(0, start, len)?, false)?
                .to_vec2::<f32>()?;
            estimates.extend(
                outputs
                    .iter()
                    .map(|o| decode_targets(targets, yaw_sign, &o[*offset..])),
            );
        }
        Ok(Some(estimates))
    }

    /// The guess for one processed frame (any size; resized to the network's input).
    pub fn estimate(&mut self, frame: &GrayImage) -> candle_core::Result<PoseGuess> {
        let x = self.input_tensor(frame)?;
        self.estimate_batch(&x)?
            .pop()
            .ok_or_else(|| candle_core::Error::Msg("no guess for the frame".into()))
    }

    /// The guess for one processed frame from it and its three mirror images; see
    /// [`Self::estimate_batch_mirrored`].
    pub fn estimate_mirrored(&mut self, frame: &GrayImage) -> candle_core::Result<PoseGuess> {
        let x = self.input_tensor(frame)?;
        self.estimate_batch_mirrored(&x)?
            .pop()
            .ok_or_else(|| candle_core::Error::Msg("no guess for the frame".into()))
    }

    /// Guesses for a batch of frames (as [`Self::estimate_batch`]) from each frame and its
    /// three mirror images ([`crate::mirror`]): the class is the frame's own; the pose is the
    /// mean of its own estimate and its mirror images', mapped back. In a set with classes
    /// split by the sign of yaw (M3) each mirror image is classified too and regressed by its
    /// own class (a reflection turns `ellipsoid+` into `ellipsoid-`), and left out if that is
    /// of another shape; in the others a mirror image's class is the frame's. Only for a skin
    /// symmetric about both palm axes; a one-shape set (learned from a real skin, not
    /// symmetric) refuses it.
    pub fn estimate_batch_mirrored(&self, frames: &Inputs) -> candle_core::Result<Vec<PoseGuess>> {
        if !self.card.model_set.has_classifier() {
            candle_core::bail!(
                "a Single model set estimates from the frame alone: its skin is not known to be \
                 symmetric; drop the mirror option (`perception: (mirror: false)`, no `--mirror`)"
            );
        }
        let set = self.card.model_set.classes();
        let signed = set.iter().any(|c| c.yaw_sign.is_some());
        let mut guesses = Vec::with_capacity(frames.len());
        // 64 frames and their mirror images in one batch of 256.
        for start in (0..frames.len()).step_by(64) {
            let chunk = frames.narrow(start, 64.min(frames.len() - start))?;
            let n = chunk.len();
            let images = Mirror::ALL
                .iter()
                .map(|m| chunk.map(|f| m.frames(f)))
                .collect::<candle_core::Result<Vec<_>>>()?;
            let images = Inputs::cat(&images)?;
            let classes = if signed {
                self.classify(&images)?
            } else {
                self.classify(&chunk)?.repeat(Mirror::ALL.len())
            };
            let all = self.guesses_for(&images, &classes)?;
            for i in 0..n {
                let mut guess = all[i];
                let class = &set[guess.class];
                let (edge, period) = (class.is_edge(), class.yaw_period_deg());
                let estimates: Vec<Estimate> = Mirror::ALL
                    .iter()
                    .enumerate()
                    .map(|(k, m)| (m, &all[k * n + i]))
                    .filter(|(_, seen)| set[seen.class].shapes == class.shapes)
                    .map(|(m, seen)| m.unmirror(seen.estimate, edge, period))
                    .collect();
                guess.estimate = mirror::mean(&estimates, period);
                guess.flat_top = edge && guess.estimate.x_mm.is_some_and(is_flat_top);
                guesses.push(guess);
            }
        }
        Ok(guesses)
    }

    /// The frame, resized to each of the networks' inputs, as a batch of one frame.
    fn input_tensor(&mut self, frame: &GrayImage) -> candle_core::Result<Inputs> {
        let mut sizes = Vec::with_capacity(self.to_input.len());
        for (px, to_input) in &mut self.to_input {
            let px = *px;
            let input = if frame.dimensions() == (px as u32, px as u32) {
                frame
            } else {
                to_input
                    .process(frame, &mut self.resized)
                    .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
                &self.resized
            };
            let data: Vec<f32> = input
                .as_raw()
                .iter()
                .map(|&v| f32::from(v) / 255.0)
                .collect();
            sizes.push((px, Tensor::from_vec(data, (1, 1, px, px), &Device::Cpu)?));
        }
        Inputs::new(sizes)
    }
}

/// The card's classifier, checked against its model set: first, and with an output per
/// class (or, taken from a finer set, a class for each output: `merged_into`).
fn checked_classifier(card: &ModelCard) -> Result<&NetworkCard, String> {
    let Some(first) = card.networks.first().filter(|n| n.name == "classifier") else {
        return Err("the first network must be the classifier".into());
    };
    let classes = card.model_set.classes();
    if first.merged_into.is_empty() && first.config.outputs != classes.len() {
        return Err(format!(
            "the classifier has {} outputs; {:?} has {} classes",
            first.config.outputs,
            card.model_set,
            classes.len()
        ));
    }
    if !first.merged_into.is_empty()
        && (first.merged_into.len() != first.config.outputs
            || first.merged_into.iter().any(|&c| c >= classes.len()))
    {
        return Err(format!(
            "the classifier's merged_into ({:?}) must name one of {:?}'s {} classes for each of \
             its {} outputs",
            first.merged_into,
            card.model_set,
            classes.len(),
            first.config.outputs
        ));
    }
    Ok(first)
}

/// Each file of a folder by name, with its size (bytes) and modification time.
type FilesStamp = Vec<(std::ffi::OsString, u64, SystemTime)>;

/// The [`FilesStamp`] of `dir`, sorted by name; `None` if the folder or a file's details
/// cannot be read.
fn files_stamp(dir: &Path) -> Option<FilesStamp> {
    let mut stamp = std::fs::read_dir(dir)
        .ok()?
        .map(|entry| {
            let entry = entry.ok()?;
            let meta = entry.metadata().ok()?;
            Some((entry.file_name(), meta.len(), meta.modified().ok()?))
        })
        .collect::<Option<FilesStamp>>()?;
    stamp.sort();
    Some(stamp)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A copy of the shipped M2 set in a fresh folder.
    fn copied_m2() -> tempfile::TempDir {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/m2");
        let dir = tempfile::tempdir().expect("a temporary folder");
        for entry in std::fs::read_dir(&shipped).expect("the shipped M2 set") {
            let entry = entry.expect("a file of the set");
            std::fs::copy(entry.path(), dir.path().join(entry.file_name())).expect("copied");
        }
        dir
    }

    /// `dir`'s card with `from` replaced by `to` (once).
    fn edit_card(dir: &Path, from: &str, to: &str) {
        let path = dir.join(crate::card::CARD_FILE);
        let text = std::fs::read_to_string(&path).expect("read");
        assert!(text.contains(from), "the card holds {from:?}");
        std::fs::write(&path, text.replacen(from, to, 1)).expect("written");
    }

    #[test]
    fn a_huge_head_offset_is_refused_not_a_panic() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/m3");
        for entry in std::fs::read_dir(&shipped).expect("the shipped M3 set") {
            let entry = entry.expect("a file of the set");
            std::fs::copy(entry.path(), dir.path().join(entry.file_name())).expect("copied");
        }
        PoseModel::load(dir.path()).expect("the copy loads");
        edit_card(
            dir.path(),
            "head_offset: Some(0)",
            "head_offset: Some(18446744073709551615)",
        );
        let e = PoseModel::load(dir.path())
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("beyond"), "{e}");
    }

    #[test]
    fn a_missing_network_or_one_of_other_shapes_is_refused() {
        let dir = copied_m2();
        std::fs::remove_file(dir.path().join("cylinder.safetensors")).expect("removed");
        let e = PoseModel::load(dir.path()).err().expect("refused");
        assert!(
            matches!(&e, CardError::Weights { file, .. } if file == "cylinder.safetensors"),
            "{e}"
        );
        let dir = copied_m2();
        // the sphere's weights where the card names the ellipsoid's (3 outputs, not 4)
        std::fs::copy(
            dir.path().join("sphere.safetensors"),
            dir.path().join("ellipsoid.safetensors"),
        )
        .expect("copied");
        let e = PoseModel::load(dir.path())
            .err()
            .expect("refused")
            .to_string();
        assert!(
            e.contains("ellipsoid.safetensors") && e.contains("shape"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_weights_are_refused_by_tensor() {
        let dir = copied_m2();
        let path = dir.path().join("edge.safetensors");
        let mut tensors =
            candle_core::safetensors::load(&path, &Device::Cpu).expect("the shipped weights");
        let head = tensors.get("head.bias").expect("a head bias").clone();
        let nan = Tensor::full(f32::NAN, head.shape(), &Device::Cpu).expect("a tensor");
        tensors.insert("head.bias".into(), nan);
        candle_core::safetensors::save(&tensors, &path).expect("saved");
        let e = PoseModel::load(dir.path())
            .err()
            .expect("refused")
            .to_string();
        assert!(
            e.contains("edge.safetensors") && e.contains("head.bias") && e.contains("non-finite"),
            "{e}"
        );
    }

    #[test]
    fn a_shared_set_guesses_as_a_fresh_one_and_a_changed_folder_is_read_again() {
        let dir = copied_m2();
        let frame = GrayImage::from_fn(64, 64, |x, y| image::Luma([((x * 7 + y * 3) % 256) as u8]));
        let mut fresh = PoseModel::load(dir.path()).expect("loads");
        let mut first = PoseModel::load_shared(dir.path()).expect("loads");
        let mut second = PoseModel::load_shared(dir.path()).expect("shared");
        let want = fresh.estimate(&frame).expect("a guess");
        assert_eq!(first.estimate(&frame).expect("a guess"), want);
        assert_eq!(second.estimate(&frame).expect("a guess"), want);
        // broken weights of another size: the next load reads the folder again and says so
        std::fs::write(dir.path().join("edge.safetensors"), b"not weights").expect("written");
        assert!(matches!(
            PoseModel::load_shared(dir.path()),
            Err(CardError::Weights { .. })
        ));
    }
}
