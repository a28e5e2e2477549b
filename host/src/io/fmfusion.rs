//! FM-Fusion's map folder (DESIGN §7).
//!
//! - `instance_info.txt`: `id;label(score);observations;label_measurements;points;`
//! - `instance_box.txt`: `id;cx,cy,cz;R00,…,R22;ex,ey,ez;` (R a yaw-only rotation of the box)
//! - `NNNN.ply`: the points of instance NNNN (x, y, z, colour).
//!
//! Lines starting with `#` are comments. The box yaw is `atan2(R10, R00)`; extents are reordered
//! so length ≥ width as in the interchange layout (the yaw turns by 90° when they swap).

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Point3, Vector3};

use super::{ReadError, parse_f32, parse_id, ply};
use crate::labels::normalise_label;
use crate::scene::{Scene, SceneNode};

/// Reads an FM-Fusion scene folder.
pub(crate) fn read(dir: &Path) -> Result<Scene, ReadError> {
    let labels = read_info(&dir.join("instance_info.txt"))?;
    let boxes = read_boxes(&dir.join("instance_box.txt"))?;
    let (mut nodes, mut points, mut instances) = (Vec::new(), Vec::new(), Vec::new());
    for (id, label, score) in labels {
        let box_path = dir.join("instance_box.txt");
        let Some(&(center, extent, yaw)) = boxes.get(&id) else {
            return Err(ReadError::format(&box_path, format!("no box for instance {id:04}")));
        };
        let ply_path = dir.join(format!("{id:04}.ply"));
        let cloud = ply::read_points(&ply_path)?;
        instances.extend(std::iter::repeat_n(id, cloud.points.len()));
        points.extend(cloud.points);
        nodes.push(SceneNode { id, label, score, center, extent, yaw: Some(yaw) });
    }
    Ok(Scene { name: String::new(), nodes, points, instances })
}

fn lines(path: &Path) -> Result<Vec<(u64, String)>, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::io(path, e))?;
    Ok(text
        .lines()
        .enumerate()
        .map(|(i, l)| (i as u64 + 1, l.trim().to_owned()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .collect())
}

/// `(id, label, score)` per instance, in file order.
fn read_info(path: &Path) -> Result<Vec<(u16, String, f32)>, ReadError> {
    let mut out = Vec::new();
    for (line, text) in lines(path)? {
        let fields: Vec<&str> = text.split(';').collect();
        let id = parse_id(fields[0]).map_err(|m| ReadError::field(path, line, "instance_id", m))?;
        let class = fields
            .get(1)
            .ok_or_else(|| ReadError::field(path, line, "semantic_class", "missing"))?;
        let (label, score) = match class.split_once('(') {
            Some((label, rest)) => {
                let score = rest.trim_end_matches(')');
                let score = parse_f32(score)
                    .map_err(|m| ReadError::field(path, line, "semantic_class", m))?;
                (label, score)
            }
            None => (*class, 1.0),
        };
        if label.trim().is_empty() {
            return Err(ReadError::field(path, line, "semantic_class", "empty label"));
        }
        out.push((id, normalise_label(label), score));
    }
    Ok(out)
}

type Box3 = (Point3<f32>, Vector3<f32>, f32);

/// Center, yaw-aligned extent (length ≥ width) and yaw per instance.
fn read_boxes(path: &Path) -> Result<HashMap<u16, Box3>, ReadError> {
    let mut out = HashMap::new();
    for (line, text) in lines(path)? {
        let fields: Vec<&str> = text.split(';').collect();
        let id = parse_id(fields[0]).map_err(|m| ReadError::field(path, line, "instance_id", m))?;
        let numbers = |index: usize, name: &str, count: usize| -> Result<Vec<f32>, ReadError> {
            let field =
                fields.get(index).ok_or_else(|| ReadError::field(path, line, name, "missing"))?;
            let values = field
                .split(',')
                .map(parse_f32)
                .collect::<Result<Vec<_>, _>>()
                .map_err(|m| ReadError::field(path, line, name, m))?;
            if values.len() != count {
                let m = format!("{} values, {count} expected", values.len());
                return Err(ReadError::field(path, line, name, m));
            }
            Ok(values)
        };
        let c = numbers(1, "center", 3)?;
        let r = numbers(2, "rotation", 9)?;
        let e = numbers(3, "extent", 3)?;
        if e.iter().any(|&v| v < 0.0) {
            return Err(ReadError::field(path, line, "extent", "extent is negative"));
        }
        let mut yaw = r[3].atan2(r[0]);
        let (mut length, mut width) = (e[0], e[1]);
        if width > length {
            std::mem::swap(&mut length, &mut width);
            yaw += std::f32::consts::FRAC_PI_2;
        }
        let center = Point3::new(c[0], c[1], c[2]);
        out.insert(id, (center, Vector3::new(length, width, e[2]), yaw));
    }
    Ok(out)
}
