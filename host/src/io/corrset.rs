//! Correspondence sets (`../shared/data/corr-sets/README.md`): a header line
//! `# gt r00 … r22 tx ty tz N <N> inliers <K> ratio <r> … kind <kind> …` then `N` lines of
//! `px py pz qx qy qz` (metres, `q = R p + t`), and an optional `<same>.inliers` file with the
//! 0-based indices of the true inliers.

use std::path::Path;

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, Vector3};

use super::{ReadError, parse_f32};
use crate::metrics::Transform64;

/// One correspondence set with its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrSet {
    /// Source points.
    pub src: Vec<Point3<f32>>,
    /// Reference points, `reference[i] ↔ src[i]`.
    pub reference: Vec<Point3<f32>>,
    /// Ground-truth `T_ref_src`.
    pub t_ref_src: Transform64,
    /// The header's `kind` (`se3`, `4dof`, `real-3dmatch-fpfh`, …).
    pub kind: String,
    /// True inlier indices, when the `.inliers` file exists.
    pub inliers: Option<Vec<usize>>,
}

impl CorrSet {
    /// Share of true inliers, when known.
    pub fn inlier_ratio(&self) -> Option<f64> {
        self.inliers.as_ref().map(|i| i.len() as f64 / self.src.len().max(1) as f64)
    }
}

/// Reads the set at `path` (and `path` with extension `.inliers` when present).
pub fn read_corr_set(path: &Path) -> Result<CorrSet, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::io(path, e))?;
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or_else(|| ReadError::format(path, "empty file"))?;
    let tokens: Vec<&str> = header.trim_start_matches('#').split_whitespace().collect();
    if tokens.first() != Some(&"gt") || tokens.len() < 13 {
        return Err(ReadError::field(path, 1, "header", "expected `# gt r00 … r22 tx ty tz …`"));
    }
    let numbers: Vec<f64> = tokens[1..13]
        .iter()
        .map(|t| t.parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| ReadError::field(path, 1, "gt", "12 numbers expected"))?;
    let rotation = Matrix3::from_row_slice(&numbers[..9]);
    if (rotation.transpose() * rotation - Matrix3::identity()).abs().max() > 1e-3 {
        return Err(ReadError::field(path, 1, "gt", "rotation is not orthonormal"));
    }
    let t_ref_src = Transform64::from_parts(
        Translation3::from(Vector3::new(numbers[9], numbers[10], numbers[11])),
        Rotation3::from_matrix(&rotation),
    );
    let value =
        |key: &str| tokens.iter().position(|t| *t == key).and_then(|i| tokens.get(i + 1)).copied();
    let kind = value("kind").unwrap_or("unknown").to_owned();
    let (mut src, mut reference) = (Vec::new(), Vec::new());
    for (i, line) in lines {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 6 {
            let m = format!("{} values, 6 expected", fields.len());
            return Err(ReadError::field(path, i as u64 + 1, "correspondence", m));
        }
        let mut v = [0.0f32; 6];
        for (k, (slot, text)) in v.iter_mut().zip(&fields).enumerate() {
            let name = ["px", "py", "pz", "qx", "qy", "qz"][k];
            *slot = parse_f32(text).map_err(|m| ReadError::field(path, i as u64 + 1, name, m))?;
        }
        src.push(Point3::new(v[0], v[1], v[2]));
        reference.push(Point3::new(v[3], v[4], v[5]));
    }
    if let Some(n) = value("N").and_then(|n| n.parse::<usize>().ok())
        && n != src.len()
    {
        return Err(ReadError::format(path, format!("header says N {n}, file has {}", src.len())));
    }
    let inliers_path = path.with_extension("inliers");
    let inliers = if inliers_path.is_file() {
        let text =
            std::fs::read_to_string(&inliers_path).map_err(|e| ReadError::io(&inliers_path, e))?;
        let mut out = Vec::new();
        for (i, l) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let index =
                l.trim().parse::<usize>().ok().filter(|&x| x < src.len()).ok_or_else(|| {
                    ReadError::field(
                        &inliers_path,
                        i as u64 + 1,
                        "index",
                        format!("{l:?} is not an index below N"),
                    )
                })?;
            out.push(index);
        }
        Some(out)
    } else {
        None
    };
    Ok(CorrSet { src, reference, t_ref_src, kind, inliers })
}
