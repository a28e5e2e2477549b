//! Binary or ASCII PLY point clouds through `ply-rs-bw`: float/double x, y, z and, when
//! present, an integer `instance` per vertex. Other properties (colour) are skipped.

use std::path::Path;

use nalgebra::Point3;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult};

use super::ReadError;

/// One vertex as read.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Vertex {
    pub xyz: [f64; 3],
    pub instance: Option<i64>,
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, key: &str, property: Property) -> PropertyAccessResult {
        let axis = match key {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            "instance" | "instance_id" | "label" => {
                self.instance = match property {
                    Property::Int(v) => Some(v.into()),
                    Property::UInt(v) => Some(v.into()),
                    Property::Short(v) => Some(v.into()),
                    Property::UShort(v) => Some(v.into()),
                    Property::Char(v) => Some(v.into()),
                    Property::UChar(v) => Some(v.into()),
                    _ => return PropertyAccessResult::UnsupportedType,
                };
                return PropertyAccessResult::Set;
            }
            _ => return PropertyAccessResult::Ignored,
        };
        self.xyz[axis] = match property {
            Property::Float(v) => v.into(),
            Property::Double(v) => v,
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

/// The points of a PLY file, with their instance ids when `instance` is a vertex property.
pub(crate) struct PointCloud {
    pub points: Vec<Point3<f32>>,
    pub instances: Option<Vec<i64>>,
}

/// Reads the `vertex` element of the PLY file at `path`.
pub(crate) fn read_points(path: &Path) -> Result<PointCloud, ReadError> {
    let file = std::fs::File::open(path).map_err(|e| ReadError::io(path, e))?;
    let mut reader = ply_rs_bw::parser::Reader::new(std::io::BufReader::new(file));
    let parser = Parser::<Vertex>::new();
    let bad = |e: ply_rs_bw::parser::ParseError| {
        ReadError::format(path, format!("not a valid PLY file: {e}"))
    };
    let header = parser.read_header(&mut reader).map_err(bad)?;
    let element = header
        .elements
        .get("vertex")
        .ok_or_else(|| ReadError::format(path, "no `vertex` element"))?;
    for axis in ["x", "y", "z"] {
        if !element.properties.contains_key(axis) {
            return Err(ReadError::format(path, format!("vertex has no `{axis}` property")));
        }
    }
    let has_instance =
        ["instance", "instance_id", "label"].iter().any(|k| element.properties.contains_key(*k));
    let vertices = match super::ply_binary::Layout::of(&header) {
        Some(layout) => layout.read(reader.get_mut()).map_err(|e| {
            ReadError::format(path, format!("not a valid PLY file: vertex data: {e}"))
        })?,
        None => {
            // Elements before `vertex` must be consumed in file order.
            let mut vertices = Vec::new();
            for (name, e) in &header.elements {
                let read = parser.read_payload_for_element(&mut reader, e, &header).map_err(bad)?;
                if name == "vertex" {
                    vertices = read;
                    break;
                }
            }
            vertices
        }
    };
    let mut points = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        if !v.xyz.iter().all(|c| c.is_finite()) {
            return Err(ReadError::format(path, format!("vertex {i} has a non-finite coordinate")));
        }
        points.push(Point3::new(v.xyz[0] as f32, v.xyz[1] as f32, v.xyz[2] as f32));
    }
    let instances =
        has_instance.then(|| vertices.iter().map(|v| v.instance.unwrap_or(-1)).collect());
    Ok(PointCloud { points, instances })
}
