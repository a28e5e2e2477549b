//! Reading scene graphs and pair sets from disk.
//!
//! Two scene layouts are understood, detected from the files a folder holds:
//! - the interchange layout (DESIGN §7): `nodes.csv` + binary `points.ply` with an `instance`
//!   property;
//! - FM-Fusion's output: `instance_info.txt`, `instance_box.txt` and one `NNNN.ply` per instance.

mod corrset;
mod fmfusion;
mod interchange;
mod pairset;
mod ply;
mod ply_binary;

use std::path::{Path, PathBuf};

pub use corrset::{CorrSet, read_corr_set};
pub use pairset::{Pair, PairSet, read_transform};

use crate::scene::Scene;

/// Why a file could not be read. Every variant names the file; field errors name the line.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A field of a line is missing or malformed.
    #[error("{}:{line}: field `{field}`: {message}", path.display())]
    Field {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// The field's name.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The file as a whole is malformed (bad header, missing property, inconsistent counts).
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The folder holds no known scene layout.
    #[error(
        "{}: not a scene folder (expected nodes.csv + points.ply, or FM-Fusion's \
         instance_info.txt + instance_box.txt)",
        path.display()
    )]
    UnknownLayout {
        /// The folder.
        path: PathBuf,
    },
}

impl ReadError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io { path: path.to_path_buf(), source }
    }

    pub(crate) fn field(path: &Path, line: u64, field: &str, message: impl Into<String>) -> Self {
        Self::Field { path: path.to_path_buf(), line, field: field.into(), message: message.into() }
    }

    pub(crate) fn format(path: &Path, message: impl Into<String>) -> Self {
        Self::Format { path: path.to_path_buf(), message: message.into() }
    }
}

/// The layout a scene folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneLayout {
    /// `nodes.csv` + `points.ply`.
    Interchange,
    /// FM-Fusion's `instance_info.txt` + `instance_box.txt` + `NNNN.ply`.
    FmFusion,
}

/// Which layout `dir` holds, if any.
pub fn detect_layout(dir: &Path) -> Option<SceneLayout> {
    if dir.join("nodes.csv").is_file() {
        Some(SceneLayout::Interchange)
    } else if dir.join("instance_info.txt").is_file() && dir.join("instance_box.txt").is_file() {
        Some(SceneLayout::FmFusion)
    } else {
        None
    }
}

/// Reads the scene in `dir`, whichever layout it holds.
pub fn read_scene(dir: &Path) -> Result<Scene, ReadError> {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let mut scene = match detect_layout(dir) {
        Some(SceneLayout::Interchange) => interchange::read(dir)?,
        Some(SceneLayout::FmFusion) => fmfusion::read(dir)?,
        None => return Err(ReadError::UnknownLayout { path: dir.to_path_buf() }),
    };
    scene.name = name;
    Ok(scene)
}

/// Parses a finite f32, or says why not.
pub(crate) fn parse_f32(text: &str) -> Result<f32, String> {
    match text.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{text:?} is not finite")),
        Err(_) => Err(format!("{text:?} is not a number")),
    }
}

/// Parses a node id (0–65535), or says why not.
pub(crate) fn parse_id(text: &str) -> Result<u16, String> {
    text.trim().parse::<u16>().map_err(|_| format!("{text:?} is not a node id (0–65535)"))
}
