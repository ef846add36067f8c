//! What can go wrong reading or writing datasets.

/// What can go wrong reading or writing datasets. Every message names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetError {
    /// No targets table in any known layout.
    #[error("no targets.csv in {0} (nor in train/, csv_train/); is this a Bristol-layout dataset?")]
    NoTargets(String),
    /// A file could not be read.
    #[error("cannot read {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A row or header is malformed.
    #[error("{path}:{line}: {reason}")]
    Malformed {
        /// The targets file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A row names an image that is not there.
    #[error("{table}:{line}: image {path} is missing")]
    MissingImage {
        /// The image file.
        path: String,
        /// The targets file.
        table: String,
        /// 1-based line.
        line: usize,
    },
    /// An image could not be decoded.
    #[error("cannot decode image {path}: {reason}")]
    BadImage {
        /// The image file.
        path: String,
        /// Why.
        reason: String,
    },
    /// A target name that is not a pose coordinate.
    #[error("unknown target '{0}'; use x, y, z, Rx, Ry, Rz (or pose_x …, pose_1 …)")]
    UnknownTarget(String),
    /// Resuming into a folder whose table has other columns.
    #[error("{path} has header '{found}', expected '{expected}'; write to another folder")]
    HeaderMismatch {
        /// The targets file.
        path: String,
        /// Its header.
        found: String,
        /// The header this writer needs.
        expected: String,
    },
    /// A split's `meta.json` names an image folder that is found nowhere.
    #[error(
        "{meta} names image_dir {image_dir:?}, which is not here; looked in {tried}: copy or link \
         the images there, or put them in an images/ folder beside targets.csv"
    )]
    NoImages {
        /// The `meta.json` file.
        meta: String,
        /// Its `image_dir`, as written.
        image_dir: String,
        /// The folders looked in, comma-separated.
        tried: String,
    },
    /// Writing failed.
    #[error("cannot write {path}: {reason}")]
    Write {
        /// The file or folder.
        path: String,
        /// Why.
        reason: String,
    },
}
