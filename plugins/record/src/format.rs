//! The recording file: a magic line, a header chunk, then one chunk per app frame.
//!
//! Every chunk is a little-endian `u32` length followed by that many bytes. The header chunk
//! is RON ([`RecordingHeader`]); a frame is two chunks, its [`FrameRecord`] as RON and the palm
//! frame as PNG (an empty chunk when no new palm frame arrived that app frame). RON keeps
//! every `f64` exactly (shortest round-trip text, `NaN` included). The writer flushes after
//! every frame, so a run that dies leaves all its finished frames readable; the reader reports
//! a cut-off last frame as [`RecordingError::Truncated`].

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::snapshot::FrameRecord;

/// The first bytes of every recording.
const MAGIC: &[u8] = b"TACPALM-RECORDING\n";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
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
        writer.write_chunk(text.as_bytes())?;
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
        let written = self
            .write_chunk(text.as_bytes())
            .and_then(|()| self.write_chunk(&png))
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

    fn write_chunk(&mut self, bytes: &[u8]) -> Result<(), RecordingError> {
        let len = u32::try_from(bytes.len()).map_err(|_| RecordingError::Corrupt {
            path: self.path.display().to_string(),
            what: "a chunk".into(),
            message: format!("{} bytes is too large for one chunk", bytes.len()),
        })?;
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
        let header: RecordingHeader = match reader.read_chunk()? {
            Some(bytes) => reader.parse(&bytes, "the header")?,
            None => {
                return Err(RecordingError::NotARecording {
                    path: shown,
                    detail: " (no header)".into(),
                });
            }
        };
        if header.format != FORMAT_VERSION {
            return Err(RecordingError::NotARecording {
                path: shown,
                detail: format!(
                    " of format {FORMAT_VERSION} (it is format {}, written by TacPalm {})",
                    header.format, header.tacpalm_version
                ),
            });
        }
        Ok((reader, header))
    }

    /// The next frame, or `None` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<RecordedFrame>, RecordingError> {
        let Some(meta) = self.read_chunk()? else {
            return Ok(None);
        };
        let Some(png) = self.read_chunk()? else {
            return Err(self.truncated());
        };
        let what = format!("frame {}", self.frames);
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
    fn read_chunk(&mut self) -> Result<Option<Vec<u8>>, RecordingError> {
        let mut len = [0u8; 4];
        let mut got = 0;
        while got < len.len() {
            match self.input.read(&mut len[got..]) {
                Ok(0) if got == 0 => return Ok(None),
                Ok(0) => return Err(self.truncated()),
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(source) => return Err(io_error(&self.path, source)),
            }
        }
        let len = u32::from_le_bytes(len);
        if len > MAX_CHUNK {
            return Err(self.corrupt(
                &format!("frame {}", self.frames),
                format!("a chunk claims {len} bytes"),
            ));
        }
        let mut bytes = vec![0; len as usize];
        match self.input.read_exact(&mut bytes) {
            Ok(()) => Ok(Some(bytes)),
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Err(self.truncated()),
            Err(source) => Err(io_error(&self.path, source)),
        }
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
