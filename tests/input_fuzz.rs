//! A deterministic mutation fuzz test over everything TacPalm parses from a file: scenes
//! (`scenes/*.ron`), model cards (the shipped `assets/models/*/model_card.ron`, and now and then
//! their weights), dataset tables (`targets.csv`) and recordings. Each case takes a valid file,
//! applies one to four random mutations (bit flips, byte changes, cut, duplicated or deleted
//! runs, numbers swapped for hostile values such as `NaN`, `inf`, `1e400` or
//! `18446744073709551615`, unknown fields, stray commas and line ends) and parses it: every
//! case must come back `Ok` or `Err` — a panic fails the test, naming the target, the case's
//! seed and the input — within [`CASE_LIMIT`] (a watchdog ends the process, naming the case,
//! if one runs past it: a hang fails too).
//!
//! The cases come from a seeded SplitMix64, so a run is reproducible. `TACPALM_FUZZ_CASES`
//! sets the total number of cases across the four targets (default [`DEFAULT_CASES`], a few
//! seconds in a debug build); `TACPALM_FUZZ_SEED` another seed. A long run outside CI:
//! `TACPALM_FUZZ_CASES=100000 cargo test --release --test input_fuzz -- --nocapture`.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use image::GrayImage;
use tacpalm::scene::{Scene, parse_ron};
use tacpalm_perception::PoseModel;
use tacpalm_perception::card::{CARD_FILE, ModelCard};
use tacpalm_perception::dataset::{Dataset, IMAGES_DIR, TARGETS_FILE};
use tacpalm_record::RecordingReader;
use tacpalm_record::format::{MAGIC, chunk_checksum};

/// Cases across all targets when `TACPALM_FUZZ_CASES` is not set.
const DEFAULT_CASES: u64 = 4000;
/// The longest one case may take before the watchdog calls it a hang.
const CASE_LIMIT: Duration = Duration::from_secs(20);

/// The four targets and their shares of the cases.
const SHARES: [(&str, u64); 4] = [
    ("scene", 35),
    ("card", 25),
    ("dataset", 25),
    ("recording", 15),
];

/// Cases for `target`: its share of the total.
fn cases_for(target: &str) -> u64 {
    let total = std::env::var("TACPALM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(DEFAULT_CASES);
    let share = SHARES
        .iter()
        .find(|(t, _)| *t == target)
        .map_or(0, |(_, s)| *s);
    (total * share / 100).max(1)
}

/// The run's seed (`TACPALM_FUZZ_SEED`, default 1).
fn base_seed() -> u64 {
    std::env::var("TACPALM_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1)
}

/// SplitMix64: the cases' randomness.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Values a hostile file puts where a number goes.
const HOSTILE_NUMBERS: &[&str] = &[
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "-1e400",
    "1e308",
    "-1e308",
    "1e-9",
    "0",
    "-0.0",
    "-1",
    "-10.0",
    "65535",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "100000",
    "1e9",
    "0.0000001",
    "",
];

/// Text a hostile file adds.
const HOSTILE_SNIPPETS: &[&str] = &[
    "bogus: 1, ",
    "treshold: 0.5, ",
    ",",
    "\n",
    "\"",
    "(",
    ")",
    "[",
    "]",
    "Some(",
    "None",
    "\u{0}",
    "é",
    "1,5",
    "\r\n",
];

/// One random mutation of `bytes`, in place.
fn mutate_once(bytes: &mut Vec<u8>, rng: &mut Rng) {
    if bytes.is_empty() {
        bytes.extend_from_slice(rng.pick(HOSTILE_SNIPPETS).as_bytes());
        return;
    }
    let at = rng.below(bytes.len());
    match rng.below(9) {
        0 => bytes[at] ^= 1 << rng.below(8),
        1 => bytes[at] = rng.next() as u8,
        2 => bytes.truncate(at),
        3 => {
            let end = (at + 1 + rng.below(64)).min(bytes.len());
            bytes.drain(at..end);
        }
        4 => {
            let end = (at + 1 + rng.below(64)).min(bytes.len());
            let run = bytes[at..end].to_vec();
            let to = rng.below(bytes.len() + 1);
            bytes.splice(to..to, run);
        }
        5 | 6 => replace_number(bytes, at, rng),
        7 => {
            let to = rng.below(bytes.len() + 1);
            let snippet = rng.pick(HOSTILE_SNIPPETS).as_bytes().to_vec();
            bytes.splice(to..to, snippet);
        }
        _ => insert_unknown_field(bytes, at, rng),
    }
}

/// Replaces the number nearest after `at` (a run of digits, signs, dots and exponents) with
/// a hostile one.
fn replace_number(bytes: &mut Vec<u8>, at: usize, rng: &mut Rng) {
    let is_num = |b: u8| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E');
    let Some(start) = (at..bytes.len()).find(|&i| bytes[i].is_ascii_digit()) else {
        return;
    };
    let start = (0..start)
        .rev()
        .take_while(|&i| is_num(bytes[i]))
        .last()
        .unwrap_or(start);
    let end = (start..bytes.len())
        .find(|&i| !is_num(bytes[i]))
        .unwrap_or(bytes.len());
    let value = rng.pick(HOSTILE_NUMBERS).as_bytes().to_vec();
    bytes.splice(start..end, value);
}

/// Inserts an unknown field after the first `(` at or after `at`.
fn insert_unknown_field(bytes: &mut Vec<u8>, at: usize, rng: &mut Rng) {
    if let Some(open) = (at..bytes.len()).find(|&i| bytes[i] == b'(') {
        let field = format!(
            "unknown_field_{}: {}, ",
            rng.below(100),
            rng.pick(HOSTILE_NUMBERS)
        );
        bytes.splice(open + 1..open + 1, field.into_bytes());
    }
}

/// One to four mutations of `original`.
fn mutated(original: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut bytes = original.to_vec();
    for _ in 0..=rng.below(4) {
        mutate_once(&mut bytes, rng);
    }
    bytes
}

/// The case in progress, for the watchdog: its start (ms since the watchdog began, 0: none)
/// and a description.
struct Watch {
    epoch: Instant,
    started_ms: AtomicU64,
    what: Mutex<String>,
}

/// A watchdog over the cases of one target: if a case runs past [`CASE_LIMIT`], it prints the
/// case and ends the process (a hang is a failure, not a stuck test run).
fn watchdog() -> Arc<Watch> {
    let watch = Arc::new(Watch {
        epoch: Instant::now(),
        started_ms: AtomicU64::new(0),
        what: Mutex::new(String::new()),
    });
    let seen = Arc::clone(&watch);
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_millis(200));
            let started = seen.started_ms.load(Ordering::SeqCst);
            let now = seen.epoch.elapsed().as_millis() as u64;
            if started > 0 && now.saturating_sub(started) > CASE_LIMIT.as_millis() as u64 {
                let what = seen.what.lock().map(|w| w.clone()).unwrap_or_default();
                eprintln!("input_fuzz: a case ran past {CASE_LIMIT:?} (a hang): {what}");
                std::process::exit(3);
            }
            if Arc::strong_count(&seen) == 1 {
                return;
            }
        }
    });
    watch
}

/// What a run of one target found.
struct Tally {
    cases: u64,
    ok: u64,
    slowest: Duration,
    elapsed: Duration,
}

/// Runs `cases` cases of `target`: each mutates one of `seeds` and hands it to `parse`, which
/// returns whether it was accepted. Panics (fails the test) on the first case that panics.
fn run_target(
    target: &str,
    seeds: &[(String, Vec<u8>)],
    cases: u64,
    mut parse: impl FnMut(&[u8]) -> bool,
) -> Tally {
    let watch = watchdog();
    let start = Instant::now();
    let mut tally = Tally {
        cases: 0,
        ok: 0,
        slowest: Duration::ZERO,
        elapsed: Duration::ZERO,
    };
    for case in 0..cases {
        let seed = base_seed()
            .wrapping_mul(0x2545_F491_4F6C_DD1D)
            .wrapping_add(case)
            .wrapping_add(target.len() as u64 * 1_000_003);
        let mut rng = Rng(seed);
        let (name, original) = rng.pick(seeds);
        let input = mutated(original, &mut rng);
        let what = format!("target {target}, case {case} (seed {seed}), from {name}");
        if let Ok(mut w) = watch.what.lock() {
            w.clone_from(&what);
        }
        let began = Instant::now();
        watch.started_ms.store(
            watch.epoch.elapsed().as_millis() as u64 + 1,
            Ordering::SeqCst,
        );
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| parse(&input)));
        watch.started_ms.store(0, Ordering::SeqCst);
        tally.slowest = tally.slowest.max(began.elapsed());
        match outcome {
            Ok(accepted) => {
                tally.cases += 1;
                tally.ok += u64::from(accepted);
            }
            Err(_) => {
                let shown = String::from_utf8_lossy(&input);
                let shown: String = shown.chars().take(2000).collect();
                panic!("{what} panicked on this input:\n{shown}");
            }
        }
    }
    tally.elapsed = start.elapsed();
    println!(
        "input_fuzz {target}: {} cases ({} accepted) in {:.2} s, slowest {:.1} ms",
        tally.cases,
        tally.ok,
        tally.elapsed.as_secs_f64(),
        tally.slowest.as_secs_f64() * 1e3
    );
    assert!(
        tally.slowest < CASE_LIMIT,
        "{target}: a case took {:?}",
        tally.slowest
    );
    tally
}

/// The repository's root.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file under `dir` ending in `ext`, with its bytes.
fn files(dir: &Path, ext: &str) -> Vec<(String, Vec<u8>)> {
    let mut found: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("the folder is there")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .map(|p| {
            let bytes = std::fs::read(&p).expect("readable");
            (p.display().to_string(), bytes)
        })
        .collect();
    found.sort();
    found
}

#[test]
fn mutated_scenes_parse_or_fail_cleanly() {
    let seeds = files(&root().join("scenes"), "ron");
    assert!(!seeds.is_empty());
    let dir = tempfile::tempdir().expect("a temporary folder");
    let file = dir.path().join("scene.ron");
    let mut n = 0u64;
    run_target("scene", &seeds, cases_for("scene"), |bytes| {
        n += 1;
        // Mostly the parser on the text; every tenth case the whole load from a file.
        let scene = if n.is_multiple_of(10) {
            std::fs::write(&file, bytes).expect("written");
            Scene::load(&file).ok()
        } else {
            parse_ron::<Scene>(&String::from_utf8_lossy(bytes), &file).ok()
        };
        scene.is_some_and(|s| s.validate("fuzzed scene").is_ok())
    });
}

/// A copy of a shipped model set, for cases that load its weights too.
fn copied_set(name: &str, into: &Path) -> PathBuf {
    let shipped = root().join("assets/models").join(name);
    let dir = into.join(name);
    std::fs::create_dir_all(&dir).expect("created");
    for entry in std::fs::read_dir(&shipped).expect("the shipped set") {
        let entry = entry.expect("a file of the set");
        std::fs::copy(entry.path(), dir.join(entry.file_name())).expect("copied");
    }
    dir
}

#[test]
fn mutated_model_cards_load_or_fail_cleanly() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let sets: Vec<PathBuf> = ["m1", "m2", "m3"]
        .iter()
        .map(|s| copied_set(s, tmp.path()))
        .collect();
    let seeds: Vec<(String, Vec<u8>)> = sets
        .iter()
        .map(|d| {
            let card = d.join(CARD_FILE);
            (
                card.display().to_string(),
                std::fs::read(&card).expect("read"),
            )
        })
        .collect();
    // The unmutated cards load, weights and all.
    for d in &sets {
        PoseModel::load(d).expect("a shipped set loads");
    }
    let scratch = tmp.path().join("fuzzed");
    std::fs::create_dir_all(&scratch).expect("created");
    let weights: Vec<(PathBuf, Vec<u8>)> = sets
        .iter()
        .flat_map(|d| std::fs::read_dir(d).expect("listed"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
        .map(|p| {
            let bytes = std::fs::read(&p).expect("read");
            (p, bytes)
        })
        .collect();
    let mut n = 0u64;
    run_target("card", &seeds, cases_for("card"), |bytes| {
        n += 1;
        // Which set the card came from: the weights beside it are that set's.
        let set = sets
            .iter()
            .find(|d| {
                let name = d.file_name().and_then(|f| f.to_str()).unwrap_or("");
                String::from_utf8_lossy(bytes)
                    .contains(&format!("model_set: {}", name.to_uppercase()))
            })
            .unwrap_or(&sets[2]);
        std::fs::write(set.join(CARD_FILE), bytes).expect("written");
        // One case in ten loads the set, weights and all; another one in ten does so with
        // one of its weights files damaged; the rest read the card.
        match n % 10 {
            0 => load_with_damaged_weights(&mut Rng(n), set, &weights, &scratch, bytes),
            5 => PoseModel::load(set).is_ok(),
            _ => ModelCard::load(set).is_ok(),
        }
    });
}

/// Loads the set in `set` with the card `card` and one of its weights files (of `weights`,
/// every set's) damaged, copied into `scratch`; whether it loaded.
fn load_with_damaged_weights(
    rng: &mut Rng,
    set: &Path,
    weights: &[(PathBuf, Vec<u8>)],
    scratch: &Path,
    card: &[u8],
) -> bool {
    let of_set: Vec<&(PathBuf, Vec<u8>)> = weights
        .iter()
        .filter(|(p, _)| p.parent() == Some(set))
        .collect();
    let (path, original) = *rng.pick(&of_set);
    for entry in std::fs::read_dir(set).expect("listed") {
        let entry = entry.expect("a file");
        std::fs::copy(entry.path(), scratch.join(entry.file_name())).expect("copied");
    }
    let damaged = scratch.join(path.file_name().expect("a file name"));
    std::fs::write(&damaged, mutated(original, rng)).expect("written");
    std::fs::write(scratch.join(CARD_FILE), card).expect("written");
    PoseModel::load(scratch).is_ok()
}

/// A dataset folder with ten images and the table rows that name them.
fn dataset_folder(dir: &Path) -> Vec<u8> {
    std::fs::create_dir_all(dir.join(IMAGES_DIR)).expect("created");
    let mut csv = String::from("sensor_image,object,pose_x,pose_y,pose_z,pose_Rz\n");
    for i in 0..10 {
        GrayImage::from_pixel(8, 8, image::Luma([i as u8 * 20]))
            .save(dir.join(IMAGES_DIR).join(format!("image_{i}.png")))
            .expect("saved");
        csv.push_str(&format!(
            "image_{i}.png,ellipsoid-{},{:.6},{:.6},{:.6},{:.6}\n",
            60 + i,
            i as f64 * 1.25 - 6.0,
            -(i as f64) * 0.5,
            2.0 + i as f64 * 0.2,
            i as f64 * 17.5 - 80.0
        ));
    }
    csv.into_bytes()
}

#[test]
fn mutated_dataset_tables_read_or_fail_cleanly() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let table = dataset_folder(dir.path());
    std::fs::write(dir.path().join(TARGETS_FILE), &table).expect("written");
    Dataset::open(dir.path()).expect("the unmutated table reads");
    let seeds = vec![("targets.csv".to_string(), table)];
    run_target("dataset", &seeds, cases_for("dataset"), |bytes| {
        std::fs::write(dir.path().join(TARGETS_FILE), bytes).expect("written");
        match Dataset::open(dir.path()) {
            Ok(Dataset::Single(t)) => {
                // What is accepted is finite and within range.
                let fine = t
                    .samples
                    .iter()
                    .flat_map(|s| s.pose.iter().flatten())
                    .all(|v| v.is_finite() && v.abs() <= 1e4);
                assert!(fine, "a non-finite or absurd pose was accepted");
                true
            }
            Ok(Dataset::Split { .. }) => true,
            Err(_) => false,
        }
    });
}

/// A recording's parts: the header's RON and each frame's record (RON) and PNG bytes.
struct RecordingParts {
    header: Vec<u8>,
    frames: Vec<(Vec<u8>, Vec<u8>)>,
}

impl RecordingParts {
    /// The file, each checksum computed afresh (so that damage inside a chunk reaches the
    /// parsers behind the checksum).
    fn to_file(&self) -> Vec<u8> {
        let mut file = MAGIC.to_vec();
        let mut put = |chunks: &[&[u8]]| {
            for c in chunks {
                file.extend_from_slice(&(c.len() as u32).to_le_bytes());
                file.extend_from_slice(c);
            }
            file.extend_from_slice(&chunk_checksum(chunks).to_le_bytes());
        };
        put(&[self.header.as_slice()]);
        for (meta, png) in &self.frames {
            put(&[meta.as_slice(), png.as_slice()]);
        }
        file
    }
}

/// The first frames of a real run of `scenes/default.ron` and frames that carry decisions,
/// each with its palm image: a small, realistic recording to mutate.
fn seed_recording(dir: &Path) -> RecordingParts {
    use tacpalm::commands::run::{RunArgs, run_scene};
    let full = dir.join("full.tprec");
    run_scene(&RunArgs {
        scene: root().join("scenes/default.ron"),
        seed: None,
        dry_run: false,
        record: Some(full.clone()),
    })
    .expect("the recorded run succeeds");
    let (mut reader, header) = RecordingReader::open(&full).expect("it opens");
    let mut parts = RecordingParts {
        header: ron::to_string(&header).expect("RON").into_bytes(),
        frames: Vec::new(),
    };
    let mut eventful = 0;
    while let Some(frame) = reader.next_frame().expect("intact") {
        let has_events = !frame.record.decisions.events.is_empty();
        if frame.record.frame < 3 || (has_events && eventful < 6) {
            eventful += usize::from(has_events);
            let mut png = Vec::new();
            if let Some(image) = &frame.image {
                image
                    .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                    .expect("encoded");
            }
            let meta = ron::to_string(&frame.record).expect("RON").into_bytes();
            parts.frames.push((meta, png));
        }
    }
    parts
}

#[test]
fn mutated_recordings_read_or_fail_cleanly() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let parts = seed_recording(dir.path());
    let file = dir.path().join("fuzzed.tprec");
    let whole = parts.to_file();
    std::fs::write(&file, &whole).expect("written");
    assert!(read_recording(&file), "the unmutated recording reads");
    // The seed is the whole file; every other case instead damages one chunk's content and
    // writes the file with valid checksums, for the parsers behind them.
    let seeds = vec![("a recording of scenes/default.ron".to_string(), whole)];
    let mut n = 0u64;
    run_target("recording", &seeds, cases_for("recording"), |bytes| {
        n += 1;
        if n.is_multiple_of(2) {
            std::fs::write(&file, bytes).expect("written");
        } else {
            let mut rng = Rng(n ^ 0x5EED);
            let mut damaged = RecordingParts {
                header: parts.header.clone(),
                frames: parts.frames.clone(),
            };
            let pick = rng.below(damaged.frames.len() * 2 + 1);
            let chunk = match pick {
                0 => &mut damaged.header,
                k if k % 2 == 1 => &mut damaged.frames[(k - 1) / 2].0,
                k => &mut damaged.frames[(k - 2) / 2].1,
            };
            *chunk = mutated(chunk, &mut rng);
            std::fs::write(&file, damaged.to_file()).expect("written");
        }
        read_recording(&file)
    });
}

/// Whether every frame of the recording at `path` reads.
fn read_recording(path: &Path) -> bool {
    let Ok((mut reader, _)) = RecordingReader::open(path) else {
        return false;
    };
    loop {
        match reader.next_frame() {
            Ok(Some(_)) => {}
            Ok(None) => return true,
            Err(_) => return false,
        }
    }
}

#[test]
fn the_mutator_is_deterministic_and_changes_its_input() {
    let original = b"(a: 1.5, b: [1, 2, 3], c: Some(4))".to_vec();
    let run = |seed| mutated(&original, &mut Rng(seed));
    assert_eq!(run(7), run(7));
    let changed = (0..100).filter(|&s| run(s) != original).count();
    assert!(
        changed > 90,
        "only {changed} of 100 cases changed the input"
    );
}
