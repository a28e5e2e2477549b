//! Writes generated pairs as an interchange pair set (DESIGN §7).

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;

use super::SynthPair;
use crate::scene::Scene;

/// Writes `pairs` under `dir`: `pairs.txt`, `gt/`, `matches/`, `INFO.json`, `scenes/`.
pub fn write_pair_set(dir: &Path, prefix: &str, pairs: &[SynthPair]) -> Result<()> {
    for sub in ["gt", "matches", "scenes"] {
        std::fs::create_dir_all(dir.join(sub))
            .with_context(|| format!("creating {}", dir.join(sub).display()))?;
    }
    let mut list = String::new();
    let mut info = serde_json::Map::new();
    for (i, pair) in pairs.iter().enumerate() {
        let band = (pair.overlap * 100.0).round() as u32;
        let (a, b) =
            (format!("{prefix}{i:04}_ov{band:02}_a"), format!("{prefix}{i:04}_ov{band:02}_b"));
        write_scene(&dir.join("scenes").join(&a), &pair.src)?;
        write_scene(&dir.join("scenes").join(&b), &pair.reference)?;
        let name = format!("{a}-{b}");
        list.push_str(&format!("{a} {b}\n"));
        let m = pair.t_ref_src.to_homogeneous();
        let gt: String = (0..4)
            .map(|r| {
                (0..4).map(|c| format!("{:.9}", m[(r, c)])).collect::<Vec<_>>().join(" ") + "\n"
            })
            .collect();
        write_file(&dir.join("gt").join(format!("{name}.txt")), gt.as_bytes())?;
        let matches: String = std::iter::once("# src_id ref_id\n".to_owned())
            .chain(pair.matches.iter().map(|(s, r)| format!("{s} {r}\n")))
            .collect();
        write_file(&dir.join("matches").join(format!("{name}.txt")), matches.as_bytes())?;
        info.insert(
            name,
            serde_json::json!({ "kind": "synth", "overlap_band": pair.overlap, "gt": "exact" }),
        );
    }
    write_file(&dir.join("pairs.txt"), list.as_bytes())?;
    let info = serde_json::to_string_pretty(&serde_json::Value::Object(info))?;
    write_file(&dir.join("INFO.json"), info.as_bytes())
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// `nodes.csv` and a binary little-endian `points.ply` (x, y, z float; instance int).
pub fn write_scene(dir: &Path, scene: &Scene) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut csv = String::from(
        "node_id,label,score,center_x,center_y,center_z,extent_x,extent_y,extent_z,yaw\n",
    );
    for n in &scene.nodes {
        csv.push_str(&format!(
            "{},{},{:.2},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\n",
            n.id,
            n.label,
            n.score,
            n.center.x,
            n.center.y,
            n.center.z,
            n.extent.x,
            n.extent.y,
            n.extent.z,
            n.yaw.unwrap_or(0.0)
        ));
    }
    write_file(&dir.join("nodes.csv"), csv.as_bytes())?;

    let mut ply = Ply::<DefaultElement>::new();
    ply.header.encoding = Encoding::BinaryLittleEndian;
    ply.header.comments.push("sgreg synthetic scene".to_owned());
    let mut vertex = ElementDef::new("vertex".to_owned());
    for axis in ["x", "y", "z"] {
        vertex
            .properties
            .add(PropertyDef::new(axis.to_owned(), PropertyType::Scalar(ScalarType::Float)));
    }
    vertex
        .properties
        .add(PropertyDef::new("instance".to_owned(), PropertyType::Scalar(ScalarType::Int)));
    ply.header.elements.add(vertex);
    let elements = scene
        .points
        .iter()
        .zip(&scene.instances)
        .map(|(p, &id)| {
            let mut e = DefaultElement::new();
            e.insert("x".to_owned(), Property::Float(p.x));
            e.insert("y".to_owned(), Property::Float(p.y));
            e.insert("z".to_owned(), Property::Float(p.z));
            e.insert("instance".to_owned(), Property::Int(i32::from(id)));
            e
        })
        .collect();
    ply.payload.insert("vertex".to_owned(), elements);
    let path = dir.join("points.ply");
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?,
    );
    Writer::new()
        .write_ply(&mut out, &mut ply)
        .with_context(|| format!("writing {}", path.display()))?;
    out.flush().with_context(|| format!("writing {}", path.display()))
}
