//! Writing weights files (host side, `write` feature).

use std::string::String;
use std::vec::Vec;

use crate::format::{FORMAT_VERSION, MAGIC, digest};
use crate::view::{Dims, LayerId};

/// One int8 layer to write (see [`crate::Linear`] for the conventions).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearData {
    /// Output channels.
    pub outputs: usize,
    /// Inputs per channel.
    pub inputs: usize,
    /// Real value of one input unit.
    pub in_scale: f32,
    /// Real value of one output unit, per channel.
    pub out_scale: Vec<f32>,
    /// Real value of one weight unit, per channel.
    pub weight_scale: Vec<f32>,
    /// Bias per channel at scale `in_scale · weight_scale[c]`.
    pub bias: Vec<i32>,
    /// Q31 multiplier per channel.
    pub multiplier: Vec<i32>,
    /// Shift per channel.
    pub shift: Vec<i8>,
    /// Row-major weights, `outputs × inputs`.
    pub weights: Vec<i8>,
}

/// Everything a weights file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelData {
    /// `key=value` lines.
    pub meta: String,
    /// Dimensions.
    pub dims: Dims,
    /// Label names by id.
    pub names: Vec<String>,
    /// Label table rows (each `dims.x0` values), by id.
    pub table: Vec<Vec<i8>>,
    /// Layers in [`LayerId::ALL`] order.
    pub layers: Vec<LinearData>,
    /// The optional `GTAB` section.
    pub geometry: Option<GeometryTableData>,
}

/// A `GTAB` section to write (see [`crate::GeometryTable`] for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct GeometryTableData {
    /// Rows of the cosine block.
    pub cos_entries: usize,
    /// Rows of each distance block.
    pub distance_entries: usize,
    /// Metres between two distance rows.
    pub distance_step_m: f32,
    /// Values per row.
    pub channels: usize,
    /// `(cos_entries + 2 · distance_entries) × channels` values, block after block.
    pub values: Vec<i16>,
}

fn geometry_body(g: &GeometryTableData) -> Vec<u8> {
    let mut b = Vec::new();
    for v in [g.cos_entries, g.distance_entries, g.channels, 0] {
        b.extend_from_slice(&(v as u16).to_le_bytes());
    }
    b.extend_from_slice(&g.distance_step_m.to_le_bytes());
    for v in &g.values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

fn push_section(out: &mut Vec<u8>, tag: [u8; 4], body: &[u8]) {
    out.extend_from_slice(&tag);
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(body);
    while !out.len().is_multiple_of(4) {
        out.push(0);
    }
}

fn linear_body(l: &LinearData) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&(l.outputs as u16).to_le_bytes());
    b.extend_from_slice(&(l.inputs as u16).to_le_bytes());
    b.extend_from_slice(&l.in_scale.to_le_bytes());
    for v in &l.out_scale {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in &l.weight_scale {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in l.bias.iter().chain(&l.multiplier) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend(l.shift.iter().map(|&s| s as u8));
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    b.extend(l.weights.iter().map(|&w| w as u8));
    b
}

/// Serialises `model` into a weights file (header, hash, sections).
pub fn to_bytes(model: &ModelData) -> Vec<u8> {
    let mut payload = Vec::new();
    push_section(&mut payload, *b"META", model.meta.as_bytes());
    push_section(&mut payload, *b"DIMS", &model.dims.to_bytes());
    push_section(&mut payload, *b"LNAM", &names_body(&model.names));
    let mut table = Vec::new();
    table.extend_from_slice(&(model.table.len() as u32).to_le_bytes());
    table.extend_from_slice(&(model.dims.x0 as u32).to_le_bytes());
    for row in &model.table {
        table.extend(row.iter().map(|&v| v as u8));
    }
    push_section(&mut payload, *b"LTAB", &table);
    for (id, layer) in LayerId::ALL.iter().zip(&model.layers) {
        push_section(&mut payload, id.tag(), &linear_body(layer));
    }
    if let Some(geometry) = &model.geometry {
        push_section(&mut payload, crate::GEOMETRY_TAG, &geometry_body(geometry));
    }
    with_header(payload)
}

/// `blob` with `names` and their label-table `rows` appended (new ids follow the old ones);
/// every other section is copied unchanged, the hash is recomputed.
pub fn with_extra_labels(
    blob: &[u8],
    names: &[String],
    rows: &[Vec<i8>],
) -> Result<Vec<u8>, crate::FormatError> {
    let model = crate::Model::parse(blob)?;
    let width = model.dims.x0;
    if names.len() != rows.len() || rows.iter().any(|r| r.len() != width) {
        return Err(crate::FormatError::ShapeMismatch { tag: *b"LTAB" });
    }
    let payload = &blob[crate::HEADER_LEN..];
    let mut out = Vec::new();
    let mut rest = payload;
    while rest.len() >= 8 {
        let tag = [rest[0], rest[1], rest[2], rest[3]];
        let len = u32::from_le_bytes([rest[4], rest[5], rest[6], rest[7]]) as usize;
        let body = rest.get(8..8 + len).ok_or(crate::FormatError::TruncatedSection { tag })?;
        match &tag {
            b"LNAM" => {
                let mut all: Vec<String> = model.names.iter().map(String::from).collect();
                all.extend(names.iter().cloned());
                push_section(&mut out, tag, &names_body(&all));
            }
            b"LTAB" => {
                let mut table = body.to_vec();
                let count = model.labels.len() + rows.len();
                table[..4].copy_from_slice(&(count as u32).to_le_bytes());
                table.extend(rows.iter().flatten().map(|&v| v as u8));
                push_section(&mut out, tag, &table);
            }
            _ => push_section(&mut out, tag, body),
        }
        rest = rest.get((8 + len).next_multiple_of(4)..).unwrap_or(&[]);
    }
    Ok(with_header(out))
}

/// `blob` with its `GTAB` section set to `geometry` (added, or replacing the old one); every
/// other section is copied unchanged, the hash is recomputed.
pub fn with_geometry(
    blob: &[u8],
    geometry: &GeometryTableData,
) -> Result<Vec<u8>, crate::FormatError> {
    let model = crate::Model::parse(blob)?;
    let expected = crate::GeometryTable::body_len(
        geometry.cos_entries,
        geometry.distance_entries,
        geometry.channels,
    ) - crate::GEOMETRY_HEADER_LEN;
    if geometry.channels != 3 * model.dims.qkv || 2 * geometry.values.len() != expected {
        return Err(crate::FormatError::ShapeMismatch { tag: crate::GEOMETRY_TAG });
    }
    let mut out = Vec::new();
    let mut rest = &blob[crate::HEADER_LEN..];
    while rest.len() >= 8 {
        let tag = [rest[0], rest[1], rest[2], rest[3]];
        let len = u32::from_le_bytes([rest[4], rest[5], rest[6], rest[7]]) as usize;
        let body = rest.get(8..8 + len).ok_or(crate::FormatError::TruncatedSection { tag })?;
        if tag != crate::GEOMETRY_TAG {
            push_section(&mut out, tag, body);
        }
        rest = rest.get((8 + len).next_multiple_of(4)..).unwrap_or(&[]);
    }
    push_section(&mut out, crate::GEOMETRY_TAG, &geometry_body(geometry));
    let written = with_header(out);
    crate::Model::parse(&written)?;
    Ok(written)
}

fn names_body(names: &[String]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(&(names.len() as u32).to_le_bytes());
    let mut offset = 0u32;
    body.extend_from_slice(&offset.to_le_bytes());
    for n in names {
        offset += n.len() as u32;
        body.extend_from_slice(&offset.to_le_bytes());
    }
    for n in names {
        body.extend_from_slice(n.as_bytes());
    }
    body
}

fn with_header(payload: Vec<u8>) -> Vec<u8> {
    let mut out = Vec::with_capacity(44 + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&digest(&payload));
    out.extend_from_slice(&payload);
    out
}
