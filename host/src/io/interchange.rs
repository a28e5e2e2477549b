//! The interchange layout (DESIGN §7): `nodes.csv` and `points.ply`.
//!
//! `nodes.csv` has a header line naming its columns:
//! `node_id,label,score,center_x,center_y,center_z,extent_x,extent_y,extent_z[,yaw]`
//! (`score` and `yaw` optional, columns found by name). `points.ply` carries `x, y, z` and an
//! integer `instance` (= node_id) per point; points of instance −1 or of unknown ids belong to
//! no node and are dropped.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Point3, Vector3};

use super::{ReadError, parse_f32, parse_id, ply};
use crate::labels::normalise_label;
use crate::scene::{Scene, SceneNode};

const REQUIRED: [&str; 8] =
    ["node_id", "label", "center_x", "center_y", "center_z", "extent_x", "extent_y", "extent_z"];

/// Reads `dir/nodes.csv` and `dir/points.ply`.
pub(crate) fn read(dir: &Path) -> Result<Scene, ReadError> {
    let nodes = read_nodes(&dir.join("nodes.csv"))?;
    let ply_path = dir.join("points.ply");
    let cloud = ply::read_points(&ply_path)?;
    let instances = cloud
        .instances
        .ok_or_else(|| ReadError::format(&ply_path, "vertex has no `instance` property"))?;
    // Node ids as a table over all u16 ids (a hash per point showed in the read time).
    let mut known = vec![false; usize::from(u16::MAX) + 1];
    for n in &nodes {
        known[usize::from(n.id)] = true;
    }
    let (mut points, mut owners) = (Vec::with_capacity(instances.len()), Vec::new());
    for (p, instance) in cloud.points.into_iter().zip(instances) {
        if let Ok(id) = u16::try_from(instance)
            && known[usize::from(id)]
        {
            points.push(p);
            owners.push(id);
        }
    }
    Ok(Scene { name: String::new(), nodes, points, instances: owners })
}

/// Reads a `nodes.csv`.
pub(crate) fn read_nodes(path: &Path) -> Result<Vec<SceneNode>, ReadError> {
    let file = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(file);
    let header = reader.headers().map_err(|e| ReadError::format(path, e.to_string()))?.clone();
    let column: HashMap<&str, usize> = header.iter().enumerate().map(|(i, h)| (h, i)).collect();
    if let Some(missing) = REQUIRED.iter().find(|c| !column.contains_key(*c)) {
        return Err(ReadError::format(path, format!("header has no `{missing}` column")));
    }
    let mut nodes = Vec::new();
    let mut seen = HashSet::new();
    for record in reader.records() {
        let record = record.map_err(|e| ReadError::format(path, e.to_string()))?;
        let line = record.position().map_or(0, |p| p.line());
        let text = |name: &str| -> Result<&str, ReadError> {
            column
                .get(name)
                .and_then(|&i| record.get(i))
                .filter(|t| !t.is_empty())
                .ok_or_else(|| ReadError::field(path, line, name, "missing"))
        };
        let number = |name: &str| -> Result<f32, ReadError> {
            parse_f32(text(name)?).map_err(|m| ReadError::field(path, line, name, m))
        };
        let id =
            parse_id(text("node_id")?).map_err(|m| ReadError::field(path, line, "node_id", m))?;
        if !seen.insert(id) {
            return Err(ReadError::field(path, line, "node_id", format!("id {id} appears twice")));
        }
        let extent = Vector3::new(number("extent_x")?, number("extent_y")?, number("extent_z")?);
        if let Some(axis) = (0..3).find(|&a| extent[a] < 0.0) {
            let name = ["extent_x", "extent_y", "extent_z"][axis];
            return Err(ReadError::field(path, line, name, "extent is negative"));
        }
        let optional = |name: &str| -> Result<Option<f32>, ReadError> {
            match column.get(name).and_then(|&i| record.get(i)).filter(|t| !t.is_empty()) {
                Some(t) => {
                    parse_f32(t).map(Some).map_err(|m| ReadError::field(path, line, name, m))
                }
                None => Ok(None),
            }
        };
        nodes.push(SceneNode {
            id,
            label: normalise_label(text("label")?),
            score: optional("score")?.unwrap_or(1.0),
            center: Point3::new(number("center_x")?, number("center_y")?, number("center_z")?),
            extent,
            yaw: optional("yaw")?,
        });
    }
    Ok(nodes)
}
