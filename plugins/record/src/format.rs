//! The recording file: a magic line, a header chunk, then one chunk per app frame.
//!
//! Every chunk is a little-endian `u32` length followed by that many bytes. The header chunk
//! is RON ([`RecordingHeader`]); a frame is two chunks, its [`FrameRecord`] as RON and the palm
//! frame as PNG (an empty chunk when no new palm frame arrived that app frame). RON keeps
//! every `f64` exactly (shortest round-trip text, `NaN` included). The header and each frame
//! are followed by their checksum: the CRC-32 (IEEE) of their chunks, length prefixes
//! included, as a little-endian `u32`; the reader checks it before it parses anything, and a
//! mismatch is [`RecordingError::Corrupt`] naming the frame. The writer flushes after every
//! frame, so a run that dies leaves all its finished frames readable; the reader reports a
//! cut-off last frame as [`RecordingError::Truncated`].
//!
//! Format 1 (before checksums) is refused with a message to re-record: a replay is only
//! worth what its file is, and a format-1 file's damage cannot be told from its content.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::snapshot::FrameRecord;

/// The first bytes of every recording.
pub const MAGIC: &[u8] = b"TACPALM-RECORDING\n";
/// The format version this build writes and reads (2: a CRC-32 after the header and each
/// frame; 3: the arm's command is no longer world input, and the world raises no faults after
/// the decisions).
pub const FORMAT_VERSION: u32 = 3;
/// Size of a checksum, bytes.
const CHECKSUM_BYTES: usize = 4;
/// Largest chunk the reader accepts (a 4K grey frame as PNG is far below it), bytes.
const MAX_CHUNK: u32 = 256 << 20;

/// What a recording says about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingHeader {
    /// The format version ([`FORMAT_VERSION`]).
    pub format: u32,
    /// The version of TacPalm that recorded it.
    pub tacpalm_version: String,
    /// The scene file it was run from, as given.
    pub origin: String,
    /// The scene as it was run, as RON (paths resolved, overrides such as `--seed` applied).
    pub scene: String,
}

/// Why a recording cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be created, written or opened.
    #[error("recording {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a recording, or from an incompatible version.
    #[error("{path} is not a TacPalm recording{detail}")]
    NotARecording {
        /// The file.
        path: String,
        /// What was found instead.
        detail: String,
    },
    /// A chunk does not parse.
    #[error("recording {path}, {what}: {message}")]
    Corrupt {
        /// The file.
        path: String,
        /// Which chunk.
        what: String,
        /// Why.
        message: String,
    },
    /// The file ends inside a frame (the run that wrote it died mid-write); every frame
    /// before it is intact.
    #[error(
        "recording {path} ends inside the frame after frame {after}: the run that wrote it stopped mid-write; the {frames} frames before it are intact"
    )]
    Truncated {
        /// The file.
        path: String,
        /// The last intact frame's index, if any.
        after: String,
        /// Intact frames read.
        frames: u64,
    },
}

/// One frame read back: its record and, when a new palm frame arrived, the image.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedFrame {
    /// What the world gave and what the pipeline decided.
    pub record: FrameRecord,
    /// The palm camera's frame, when a new one arrived this app frame.
    pub image: Option<GrayImage>,
}

/// Writes a recording frame by frame.
#[derive(Debug)]
pub struct RecordingWriter {
    out: BufWriter<File>,
    path: PathBuf,
    frames: u64,
    png: Vec<u8>,
}

impl RecordingWriter {
    /// Creates (or replaces) `path` and writes the header.
    pub fn create(path: &Path, header: &RecordingHeader) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| io_error(path, source))?;
        let mut writer = Self {
            out: BufWriter::new(file),
            path: path.to_path_buf(),
            frames: 0,
            png: Vec::new(),
        };
        let text = writer.serialise(header, "the header")?;
        writer.write_bytes(MAGIC)?;
        let mut crc = crc32fast::Hasher::new();
        writer.write_chunk(text.as_bytes(), &mut crc)?;
        writer.write_bytes(&crc.finalize().to_le_bytes())?;
        writer.flush()?;
        Ok(writer)
    }

    /// Appends one frame (and its palm image, if a new one arrived) and flushes it to disk.
    pub fn write_frame(
        &mut self,
        record: &FrameRecord,
        image: Option<&GrayImage>,
    ) -> Result<(), RecordingError> {
        let text = self.serialise(record, &format!("frame {}", record.frame))?;
        self.png.clear();
        if let Some(image) = image {
            encode_png(image, &mut self.png).map_err(|message| RecordingError::Corrupt {
                path: self.path.display().to_string(),
                what: format!("frame {}", record.frame),
                message,
            })?;
        }
        let png = std::mem::take(&mut self.png);
        let mut crc = crc32fast::Hasher::new();
        let written = self
            .write_chunk(text.as_bytes(), &mut crc)
            .and_then(|()| self.write_chunk(&png, &mut crc))
            .and_then(|()| self.write_bytes(&crc.finalize().to_le_bytes()))
            .and_then(|()| self.flush());
        self.png = png;
        written?;
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    fn serialise<T: Serialize>(&self, value: &T, what: &str) -> Result<String, RecordingError> {
        ron::to_string(value).map_err(|e| RecordingError::Corrupt {
            path: self.path.display().to_string(),
            what: what.to_string(),
            message: e.to_string(),
        })
    }

    /// Writes one chunk (length prefix and bytes), adding both to `crc`.
    fn write_chunk(
        &mut self,
        bytes: &[u8],
        crc: &mut crc32fast::Hasher,
    ) -> Result<(), RecordingError> {
        let len = u32::try_from(bytes.len()).map_err(|_| RecordingError::Corrupt {
            path: self.path.display().to_string(),
            what: "a chunk".into(),
            message: format!("{} bytes is too large for one chunk", bytes.len()),
        })?;
        crc.update(&len.to_le_bytes());
        crc.update(bytes);
        self.write_bytes(&len.to_le_bytes())?;
        self.write_bytes(bytes)
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), RecordingError> {
        self.out
            .write_all(bytes)
            .map_err(|source| io_error(&self.path, source))
    }

    fn flush(&mut self) -> Result<(), RecordingError> {
        self.out
            .flush()
            .map_err(|source| io_error(&self.path, source))
    }
}

/// Reads a recording frame by frame.
#[derive(Debug)]
pub struct RecordingReader {
    input: BufReader<File>,
    path: PathBuf,
    frames: u64,
    last_frame: Option<u64>,
}

impl RecordingReader {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<(Self, RecordingHeader), RecordingError> {
        let file = File::open(path).map_err(|source| io_error(path, source))?;
        let mut reader = Self {
            input: BufReader::new(file),
            path: path.to_path_buf(),
            frames: 0,
            last_frame: None,
        };
        let shown = path.display().to_string();
        let mut magic = vec![0; MAGIC.len()];
        if reader.input.read_exact(&mut magic).is_err() || magic != MAGIC {
            return Err(RecordingError::NotARecording {
                path: shown,
                detail: String::new(),
            });
        }
        let mut crc = crc32fast::Hasher::new();
        let header: RecordingHeader = match reader.read_chunk(&mut crc)? {
            Some(bytes) => reader.parse(&bytes, "the header")?,
            None => {
                return Err(RecordingError::NotARecording {
                    path: shown,
                    detail: " (no header)".into(),
                });
            }
        };
        if header.format == 1 {
            return Err(RecordingError::NotARecording {
                path: shown,
                detail: format!(
                    " this build can replay: it was recorded by an older version (TacPalm {}, \
                     format 1, without checksums); re-record it with `tacpalm run --record`",
                    header.tacpalm_version
                ),
            });
        }
        if header.format != FORMAT_VERSION {
            return Err(RecordingError::NotARecording {
                path: shown,
                detail: format!(
                    " of format {FORMAT_VERSION} (it is format {}, written by TacPalm {})",
                    header.format, header.tacpalm_version
                ),
            });
        }
        reader.check_sum(crc, "the header")?;
        Ok((reader, header))
    }

    /// The next frame, or `None` at the end of the file.
    /// A frame whose checksum does not match its bytes is [`RecordingError::Corrupt`].
    pub fn next_frame(&mut self) -> Result<Option<RecordedFrame>, RecordingError> {
        let mut crc = crc32fast::Hasher::new();
        let Some(meta) = self.read_chunk(&mut crc)? else {
            return Ok(None);
        };
        let Some(png) = self.read_chunk(&mut crc)? else {
            return Err(self.truncated());
        };
        let what = format!("frame {}", self.frames);
        self.check_sum(crc, &what)?;
        let record: FrameRecord = self.parse(&meta, &what)?;
        let image = if png.is_empty() {
            None
        } else {
            let decoded = image::load_from_memory_with_format(&png, image::ImageFormat::Png)
                .map_err(|e| self.corrupt(&what, e.to_string()))?;
            Some(decoded.into_luma8())
        };
        self.frames += 1;
        self.last_frame = Some(record.frame);
        Ok(Some(RecordedFrame { record, image }))
    }

    /// Intact frames read so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// A chunk, `None` at a clean end of file; a cut-off chunk is [`RecordingError::Truncated`].
    /// Its length prefix and bytes are added to `crc`.
    fn read_chunk(
        &mut self,
        crc: &mut crc32fast::Hasher,
    ) -> Result<Option<Vec<u8>>, RecordingError> {
        let mut len = [0u8; 4];
        if !self.read_full(&mut len)? {
            return Ok(None);
        }
        crc.update(&len);
        let len = u32::from_le_bytes(len);
        if len > MAX_CHUNK {
            return Err(self.corrupt(
                &format!("frame {}", self.frames),
                format!("a chunk claims {len} bytes (at most {MAX_CHUNK}): the file is damaged"),
            ));
        }
        // Read as far as the file goes, not allocated up front: a damaged length costs only
        // what the file holds.
        let mut bytes = Vec::new();
        match (&mut self.input)
            .take(u64::from(len))
            .read_to_end(&mut bytes)
        {
            Ok(n) if n == len as usize => {
                crc.update(&bytes);
                Ok(Some(bytes))
            }
            Ok(_) => Err(self.truncated()),
            Err(source) => Err(io_error(&self.path, source)),
        }
    }

    /// Fills `buf` from the file: `false` at a clean end of file (nothing read), a cut-off
    /// read is [`RecordingError::Truncated`].
    fn read_full(&mut self, buf: &mut [u8]) -> Result<bool, RecordingError> {
        let mut got = 0;
        while got < buf.len() {
            match self.input.read(&mut buf[got..]) {
                Ok(0) if got == 0 => return Ok(false),
                Ok(0) => return Err(self.truncated()),
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(source) => return Err(io_error(&self.path, source)),
            }
        }
        Ok(true)
    }

    /// Reads the checksum that follows `what` and compares it with `crc`, the checksum of
    /// what was read.
    fn check_sum(&mut self, crc: crc32fast::Hasher, what: &str) -> Result<(), RecordingError> {
        let mut stored = [0u8; CHECKSUM_BYTES];
        if !self.read_full(&mut stored)? {
            return Err(self.truncated());
        }
        let (stored, computed) = (u32::from_le_bytes(stored), crc.finalize());
        if stored != computed {
            return Err(self.corrupt(
                what,
                format!(
                    "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file \
                     is damaged from here on; the {} frames before it are intact",
                    self.frames
                ),
            ));
        }
        Ok(())
    }

    fn parse<T: serde::de::DeserializeOwned>(
        &self,
        bytes: &[u8],
        what: &str,
    ) -> Result<T, RecordingError> {
        let text = std::str::from_utf8(bytes).map_err(|e| self.corrupt(what, e.to_string()))?;
        ron::from_str(text).map_err(|e| self.corrupt(what, e.to_string()))
    }

    fn corrupt(&self, what: &str, message: String) -> RecordingError {
        RecordingError::Corrupt {
            path: self.path.display().to_string(),
            what: what.to_string(),
            message,
        }
    }

    fn truncated(&self) -> RecordingError {
        RecordingError::Truncated {
            path: self.path.display().to_string(),
            after: self
                .last_frame
                .map_or_else(|| "none (the header)".into(), |f| f.to_string()),
            frames: self.frames,
        }
    }
}

/// The checksum a recording stores after these chunks (the header's, or a frame's record
/// and image): the CRC-32 (IEEE) of each chunk's little-endian `u32` length and bytes, in
/// order. For tools that write or check recordings by hand; a chunk is at most 4 GiB.
pub fn chunk_checksum(chunks: &[&[u8]]) -> u32 {
    let mut crc = crc32fast::Hasher::new();
    for chunk in chunks {
        crc.update(&u32::try_from(chunk.len()).unwrap_or(u32::MAX).to_le_bytes());
        crc.update(chunk);
    }
    crc.finalize()
}

/// `value` as one line of RON (exact for every `f64`), for comparing and showing values; a
/// value RON cannot write shows as its error.
pub(crate) fn to_ron<T: Serialize>(value: &T) -> String {
    ron::to_string(value).unwrap_or_else(|e| format!("<not writable as RON: {e}>"))
}

fn encode_png(image: &GrayImage, out: &mut Vec<u8>) -> Result<(), String> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    PngEncoder::new_with_quality(out, CompressionType::Fast, FilterType::Sub)
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            image::ExtendedColorType::L8,
        )
        .map_err(|e| e.to_string())
}

fn io_error(path: &Path, source: std::io::Error) -> RecordingError {
    RecordingError::Io {
        path: path.display().to_string(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::{Decisions, WorldInput};

    fn header() -> RecordingHeader {
        RecordingHeader {
            format: FORMAT_VERSION,
            tacpalm_version: "test".into(),
            origin: "scenes/x.ron".into(),
            scene: "(name: \"x\")".into(),
        }
    }

    fn record(frame: u64) -> FrameRecord {
        FrameRecord {
            frame,
            time_s: frame as f64 / 30.0,
            input: WorldInput {
                frame_sequence: frame + 1,
                frame_timestamp_s: 0.1 + f64::EPSILON,
                ..WorldInput::default()
            },
            decisions: Decisions::default(),
        }
    }

    #[test]
    fn frames_and_images_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tprec");
        let image = GrayImage::from_fn(40, 30, |x, y| image::Luma([(x * 7 + y * 3) as u8]));
        let mut writer = RecordingWriter::create(&path, &header()).unwrap();
        writer.write_frame(&record(0), Some(&image)).unwrap();
        writer.write_frame(&record(1), None).unwrap();
        drop(writer);
        let (mut reader, read_header) = RecordingReader::open(&path).unwrap();
        assert_eq!(read_header, header());
        let first = reader.next_frame().unwrap().unwrap();
        assert_eq!(first.record, record(0));
        assert_eq!(first.image.as_ref(), Some(&image));
        let second = reader.next_frame().unwrap().unwrap();
        assert_eq!((second.record, second.image), (record(1), None));
        assert!(reader.next_frame().unwrap().is_none());
    }

    #[test]
    fn a_cut_off_file_keeps_its_finished_frames() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tprec");
        let mut writer = RecordingWriter::create(&path, &header()).unwrap();
        for f in 0..3 {
            writer.write_frame(&record(f), None).unwrap();
        }
        drop(writer);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let (mut reader, _) = RecordingReader::open(&path).unwrap();
        assert!(reader.next_frame().unwrap().is_some());
        assert!(reader.next_frame().unwrap().is_some());
        let err = reader.next_frame().unwrap_err();
        assert!(
            matches!(err, RecordingError::Truncated { frames: 2, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("after frame 1"), "{err}");
    }

    /// A recording of three frames, the first with an image; its bytes.
    fn small_recording(path: &Path) -> Vec<u8> {
        let image = GrayImage::from_fn(12, 10, |x, y| image::Luma([(x * 9 + y) as u8]));
        let mut writer = RecordingWriter::create(path, &header()).unwrap();
        writer.write_frame(&record(0), Some(&image)).unwrap();
        writer.write_frame(&record(1), None).unwrap();
        writer.write_frame(&record(2), None).unwrap();
        drop(writer);
        std::fs::read(path).unwrap()
    }

    /// Every frame of the recording at `path`, or the first error.
    fn read_all(path: &Path) -> Result<Vec<RecordedFrame>, RecordingError> {
        let (mut reader, _) = RecordingReader::open(path)?;
        let mut frames = Vec::new();
        while let Some(frame) = reader.next_frame()? {
            frames.push(frame);
        }
        Ok(frames)
    }

    #[test]
    fn every_flipped_bit_is_caught() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tprec");
        let bytes = small_recording(&path);
        assert_eq!(read_all(&path).unwrap().len(), 3);
        let flipped = dir.path().join("flipped.tprec");
        for i in 0..bytes.len() {
            for bit in [0, 3, 7] {
                let mut damaged = bytes.clone();
                damaged[i] ^= 1 << bit;
                std::fs::write(&flipped, &damaged).unwrap();
                assert!(
                    read_all(&flipped).is_err(),
                    "a flip of bit {bit} of byte {i} (of {}) read as intact",
                    bytes.len()
                );
            }
        }
    }

    #[test]
    fn the_stored_checksums_are_those_of_the_chunks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tprec");
        let mut writer = RecordingWriter::create(&path, &header()).unwrap();
        writer.write_frame(&record(0), None).unwrap();
        drop(writer);
        let header_text = ron::to_string(&header()).unwrap();
        let meta = ron::to_string(&record(0)).unwrap();
        let mut want = MAGIC.to_vec();
        for chunks in [vec![header_text.as_bytes()], vec![meta.as_bytes(), &[]]] {
            for c in &chunks {
                want.extend_from_slice(&(c.len() as u32).to_le_bytes());
                want.extend_from_slice(c);
            }
            want.extend_from_slice(&chunk_checksum(&chunks).to_le_bytes());
        }
        assert_eq!(std::fs::read(&path).unwrap(), want);
    }

    #[test]
    fn a_damaged_frame_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tprec");
        let mut bytes = small_recording(&path);
        // the last frame's record: its time is text near the end (before an empty PNG chunk
        // and the checksum)
        let at = bytes.len() - CHECKSUM_BYTES - 4 - 3;
        bytes[at] ^= 0x01;
        std::fs::write(&path, &bytes).unwrap();
        let err = read_all(&path).unwrap_err();
        assert!(matches!(err, RecordingError::Corrupt { .. }), "{err}");
        let said = err.to_string();
        assert!(
            said.contains("frame 2") && said.contains("checksum mismatch"),
            "{said}"
        );
    }

    #[test]
    fn format_1_recordings_are_refused_with_a_re_record_message() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.tprec");
        let text = ron::to_string(&RecordingHeader {
            format: 1,
            ..header()
        })
        .unwrap();
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&(text.len() as u32).to_le_bytes());
        bytes.extend_from_slice(text.as_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = RecordingReader::open(&path).unwrap_err().to_string();
        assert!(
            err.contains("older version") && err.contains("re-record"),
            "{err}"
        );
    }

    #[test]
    fn a_damaged_length_reads_no_further_than_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.tprec");
        let mut bytes = small_recording(&path);
        let header_len =
            u32::from_le_bytes(bytes[MAGIC.len()..MAGIC.len() + 4].try_into().unwrap());
        // the first frame's length prefix claims 200 MB
        let first = MAGIC.len() + 4 + header_len as usize + CHECKSUM_BYTES;
        bytes[first..first + 4].copy_from_slice(&(200u32 << 20).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = read_all(&path).unwrap_err();
        assert!(matches!(err, RecordingError::Truncated { .. }), "{err}");
    }

    #[test]
    fn other_files_are_refused_with_their_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scene.ron");
        std::fs::write(&path, "(name: \"not a recording\")").unwrap();
        let err = RecordingReader::open(&path).unwrap_err();
        assert!(
            err.to_string()
                .contains("scene.ron is not a TacPalm recording"),
            "{err}"
        );
        let err = RecordingReader::open(&dir.path().join("missing")).unwrap_err();
        assert!(err.to_string().contains("missing"), "{err}");
    }
}
