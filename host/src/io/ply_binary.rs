//! The common case of [`super::ply`] without per-property dispatch: a binary little-endian
//! payload whose elements, up to and including `vertex`, have only scalar properties is
//! read as fixed-size records, each field at its byte offset.
//!
//! Written here beside `ply-rs-bw` (which still parses every header and reads every other
//! layout): the crate hands each property of each vertex to a callback by name, which made
//! reading the two ~25 k-point clouds of a ScanNet pair a tenth of a dense registration.

use std::io::Read;

use ply_rs_bw::ply::{Encoding, Header, PropertyType, ScalarType};

use super::ply::Vertex;

/// Where the fields of one vertex record sit.
pub(super) struct Layout {
    /// Bytes of the elements before `vertex`.
    skip: usize,
    /// Vertices.
    count: usize,
    /// Bytes per vertex.
    stride: usize,
    /// Offset and type of x, y, z.
    axes: [(usize, ScalarType); 3],
    /// Offset and type of the instance id, when there is one.
    instance: Option<(usize, ScalarType)>,
}

fn size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

impl Layout {
    /// The layout of `header`'s vertex records, when the fast path applies: binary little
    /// endian, scalar properties only up to `vertex`, float or double coordinates, an integer
    /// instance id (the names [`super::ply`] accepts).
    pub(super) fn of(header: &Header) -> Option<Self> {
        if header.encoding != Encoding::BinaryLittleEndian {
            return None;
        }
        let mut skip = 0usize;
        for (name, element) in &header.elements {
            let mut offset = 0usize;
            let (mut axes, mut instance): ([Option<(usize, ScalarType)>; 3], _) =
                ([None, None, None], None);
            for (key, property) in &element.properties {
                let PropertyType::Scalar(t) = &property.data_type else { return None };
                match key.as_str() {
                    "x" | "y" | "z" if name == "vertex" => {
                        if !matches!(t, ScalarType::Float | ScalarType::Double) {
                            return None;
                        }
                        let axis = usize::from(key.as_bytes()[0] - b'x');
                        axes[axis] = Some((offset, t.clone()));
                    }
                    "instance" | "instance_id" | "label" if name == "vertex" => {
                        if matches!(t, ScalarType::Float | ScalarType::Double) {
                            return None;
                        }
                        instance = Some((offset, t.clone()));
                    }
                    _ => {}
                }
                offset += size(t);
            }
            if name == "vertex" {
                let [Some(x), Some(y), Some(z)] = axes else { return None };
                return Some(Self {
                    skip,
                    count: element.count,
                    stride: offset,
                    axes: [x, y, z],
                    instance,
                });
            }
            skip = skip.checked_add(element.count.checked_mul(offset)?)?;
        }
        None
    }

    /// Reads the vertices from `reader`, positioned just after the header.
    pub(super) fn read(&self, reader: &mut impl Read) -> std::io::Result<Vec<Vertex>> {
        std::io::copy(&mut reader.take(self.skip as u64), &mut std::io::sink())?;
        let bytes = self.count.checked_mul(self.stride).ok_or(std::io::ErrorKind::InvalidData)?;
        // Read in pieces so a header that claims billions of vertices cannot allocate them
        // before the file runs out.
        let mut payload = Vec::new();
        let read = reader.take(bytes as u64).read_to_end(&mut payload)?;
        if read < bytes {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        let float = |record: &[u8], (offset, t): &(usize, ScalarType)| -> f64 {
            let at = |n: usize| &record[*offset..*offset + n];
            match t {
                ScalarType::Double => f64::from_le_bytes(at(8).try_into().unwrap_or([0; 8])),
                _ => f64::from(f32::from_le_bytes(at(4).try_into().unwrap_or([0; 4]))),
            }
        };
        let integer = |record: &[u8], (offset, t): &(usize, ScalarType)| -> i64 {
            let at = |n: usize| &record[*offset..*offset + n];
            match t {
                ScalarType::Char => i64::from(at(1)[0] as i8),
                ScalarType::UChar => i64::from(at(1)[0]),
                ScalarType::Short => i64::from(i16::from_le_bytes([at(2)[0], at(2)[1]])),
                ScalarType::UShort => i64::from(u16::from_le_bytes([at(2)[0], at(2)[1]])),
                ScalarType::Int => {
                    i64::from(i32::from_le_bytes(at(4).try_into().unwrap_or([0; 4])))
                }
                _ => i64::from(u32::from_le_bytes(at(4).try_into().unwrap_or([0; 4]))),
            }
        };
        Ok(payload
            .chunks_exact(self.stride.max(1))
            .take(self.count)
            .map(|record| Vertex {
                xyz: [
                    float(record, &self.axes[0]),
                    float(record, &self.axes[1]),
                    float(record, &self.axes[2]),
                ],
                instance: self.instance.as_ref().map(|field| integer(record, field)),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::super::ply::read_points;

    /// One cloud written as binary little endian (the fast path) with a leading element and
    /// mixed field types, and as ASCII (`ply-rs-bw`'s path).
    fn write_both(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
        let points =
            [([0.5f64, -1.25, 3.0], 7u16), ([1e-3, 2.0, -4.5], 65535), ([0.0, 0.0, 9.75], 0)];
        let header = |format: &str| {
            format!(
                "ply\nformat {format} 1.0\nelement camera 2\nproperty float fx\nproperty uchar id\n\
                 element vertex 3\nproperty double x\nproperty uchar red\nproperty float y\n\
                 property float z\nproperty ushort instance\nend_header\n"
            )
        };
        let mut binary = header("binary_little_endian").into_bytes();
        for k in 0..2u8 {
            binary.extend(500f32.to_le_bytes());
            binary.push(k);
        }
        let mut ascii = header("ascii");
        ascii.push_str("500 0\n500 1\n");
        for (p, id) in &points {
            binary.extend(p[0].to_le_bytes());
            binary.push(200);
            binary.extend((p[1] as f32).to_le_bytes());
            binary.extend((p[2] as f32).to_le_bytes());
            binary.extend(id.to_le_bytes());
            ascii.push_str(&format!("{} 200 {} {} {id}\n", p[0], p[1], p[2]));
        }
        let (b, a) = (dir.join("binary.ply"), dir.join("ascii.ply"));
        std::fs::write(&b, binary).unwrap();
        std::fs::write(&a, ascii).unwrap();
        (b, a)
    }

    #[test]
    fn the_fast_path_reads_what_the_general_parser_reads() {
        let dir = tempfile::tempdir().unwrap();
        let (binary, ascii) = write_both(dir.path());
        let (fast, general) = (read_points(&binary).unwrap(), read_points(&ascii).unwrap());
        assert_eq!(fast.points, general.points);
        assert_eq!(fast.instances, general.instances);
        assert_eq!(fast.instances, Some(vec![7, 65535, 0]));
        assert_eq!(fast.points[1].x, 1e-3f64 as f32);
    }

    #[test]
    fn a_truncated_payload_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let (binary, _) = write_both(dir.path());
        let bytes = std::fs::read(&binary).unwrap();
        std::fs::write(&binary, &bytes[..bytes.len() - 3]).unwrap();
        let message = read_points(&binary).err().unwrap().to_string();
        assert!(message.contains("binary.ply"), "{message}");
    }
}
