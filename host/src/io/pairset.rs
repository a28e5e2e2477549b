//! Pair sets: which scenes to register and their ground truth.
//!
//! Accepted layouts of a `PAIRSET` folder:
//! - the interchange pair set (DESIGN §7): `pairs.txt` (`SRC REF` per line), `gt/SRC-REF.txt`
//!   (4×4 row-major `T_ref_src`), optional `matches/SRC-REF.txt` (`src_id ref_id` per line),
//!   optional `INFO.json` (`{"SRC-REF": {"kind": …}}`), scenes in `scenes/<name>/`;
//! - one pair folder: `src/`, `ref/` and `T_ref_src.txt` (as the FM-Fusion sample is laid out);
//! - a folder of such pair folders.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, Vector3};

use super::{ReadError, parse_id};
use crate::metrics::Transform64;

/// One pair to register.
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    /// Source scene name.
    pub src: String,
    /// Reference scene name.
    pub reference: String,
    /// Source scene folder.
    pub src_dir: PathBuf,
    /// Reference scene folder.
    pub ref_dir: PathBuf,
    /// Kind of pair (`split`, `rescan`, … ; `unknown` without INFO.json).
    pub kind: String,
    /// Ground-truth `T_ref_src`.
    pub t_ref_src: Transform64,
    /// Instance-level ground-truth matches `(src_id, ref_id)`, when the set has them.
    pub matches: Option<Vec<(u16, u16)>>,
}

impl Pair {
    /// `SRC-REF`, the name of the pair's files.
    pub fn name(&self) -> String {
        format!("{}-{}", self.src, self.reference)
    }
}

/// The pairs of a pair set, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSet {
    /// The folder given.
    pub root: PathBuf,
    /// Its pairs.
    pub pairs: Vec<Pair>,
}

#[derive(serde::Deserialize)]
struct PairInfo {
    kind: Option<String>,
}

impl PairSet {
    /// Opens the pair set at `root`, in any layout of the module docs.
    pub fn open(root: &Path) -> Result<Self, ReadError> {
        if root.join("pairs.txt").is_file() {
            return Self::open_interchange(root);
        }
        if let Some(pair) = open_pair_folder(root)? {
            return Ok(Self { root: root.to_path_buf(), pairs: vec![pair] });
        }
        let entries = std::fs::read_dir(root).map_err(|e| ReadError::io(root, e))?;
        let mut folders: Vec<PathBuf> =
            entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
        folders.sort();
        let mut pairs = Vec::new();
        for folder in folders {
            pairs.extend(open_pair_folder(&folder)?);
        }
        if pairs.is_empty() {
            return Err(ReadError::format(
                root,
                "not a pair set (expected pairs.txt, or src/ + ref/ + T_ref_src.txt)",
            ));
        }
        Ok(Self { root: root.to_path_buf(), pairs })
    }

    fn open_interchange(root: &Path) -> Result<Self, ReadError> {
        let list = root.join("pairs.txt");
        let text = std::fs::read_to_string(&list).map_err(|e| ReadError::io(&list, e))?;
        let info_path = root.join("INFO.json");
        let info: HashMap<String, PairInfo> = if info_path.is_file() {
            let text =
                std::fs::read_to_string(&info_path).map_err(|e| ReadError::io(&info_path, e))?;
            serde_json::from_str(&text).map_err(|e| ReadError::format(&info_path, e.to_string()))?
        } else {
            HashMap::new()
        };
        let mut pairs = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line_no = i as u64 + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut names = line.split_whitespace();
            let (Some(src), Some(reference), None) = (names.next(), names.next(), names.next())
            else {
                return Err(ReadError::field(&list, line_no, "pair", "expected `SRC REF`"));
            };
            let name = format!("{src}-{reference}");
            let matches_path = root.join("matches").join(format!("{name}.txt"));
            let matches =
                matches_path.is_file().then(|| read_matches(&matches_path)).transpose()?;
            pairs.push(Pair {
                src: src.to_owned(),
                reference: reference.to_owned(),
                src_dir: root.join("scenes").join(src),
                ref_dir: root.join("scenes").join(reference),
                kind: info
                    .get(&name)
                    .and_then(|i| i.kind.clone())
                    .unwrap_or_else(|| "unknown".to_owned()),
                t_ref_src: read_transform(&root.join("gt").join(format!("{name}.txt")))?,
                matches,
            });
        }
        Ok(Self { root: root.to_path_buf(), pairs })
    }
}

/// A folder with `src/`, `ref/` and `T_ref_src.txt`, if `dir` is one.
fn open_pair_folder(dir: &Path) -> Result<Option<Pair>, ReadError> {
    let gt = dir.join("T_ref_src.txt");
    if !(dir.join("src").is_dir() && dir.join("ref").is_dir() && gt.is_file()) {
        return Ok(None);
    }
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (src, reference) = match name.split_once('-') {
        Some((a, b)) => (a.to_owned(), b.to_owned()),
        None => (format!("{name}/src"), format!("{name}/ref")),
    };
    Ok(Some(Pair {
        src,
        reference,
        src_dir: dir.join("src"),
        ref_dir: dir.join("ref"),
        kind: "unknown".to_owned(),
        t_ref_src: read_transform(&gt)?,
        matches: None,
    }))
}

/// Reads a 4×4 row-major rigid transform (4 lines of 4 numbers); the rotation must be
/// orthonormal to 1e-3 and the last row `0 0 0 1`.
pub fn read_transform(path: &Path) -> Result<Transform64, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::io(path, e))?;
    let rows: Vec<(u64, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i as u64 + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .collect();
    if rows.len() != 4 {
        return Err(ReadError::format(path, format!("{} rows, a 4×4 matrix has 4", rows.len())));
    }
    let mut m = Matrix4::<f64>::zeros();
    for (r, (line, row)) in rows.iter().enumerate() {
        let values: Vec<&str> = row.split_whitespace().collect();
        if values.len() != 4 {
            let message = format!("{} values, 4 expected", values.len());
            return Err(ReadError::field(path, *line, &format!("row {r}"), message));
        }
        for (c, v) in values.iter().enumerate() {
            m[(r, c)] = v.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                ReadError::field(path, *line, &format!("m{r}{c}"), format!("{v:?} is not a number"))
            })?;
        }
    }
    let rotation: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let orthonormal = (rotation.transpose() * rotation - Matrix3::identity()).abs().max() < 1e-3
        && rotation.determinant() > 0.0;
    let last_row_ok = (m.row(3) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).abs().max() < 1e-9;
    if !orthonormal || !last_row_ok {
        return Err(ReadError::format(path, "not a rigid transform (rotation or last row)"));
    }
    let t = Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    Ok(Transform64::from_parts(Translation3::from(t), Rotation3::from_matrix(&rotation)))
}

fn read_matches(path: &Path) -> Result<Vec<(u16, u16)>, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i as u64 + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        let (Some(a), Some(b)) = (fields.first(), fields.get(1)) else {
            return Err(ReadError::field(path, line_no, "match", "expected `src_id ref_id`"));
        };
        let a = parse_id(a).map_err(|m| ReadError::field(path, line_no, "src_id", m))?;
        let b = parse_id(b).map_err(|m| ReadError::field(path, line_no, "ref_id", m))?;
        out.push((a, b));
    }
    Ok(out)
}
