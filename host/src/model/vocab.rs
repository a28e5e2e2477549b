//! The label vocabulary of the label table, built from the class lists the field uses.
//!
//! Sources (files of the shared `vocab/` folder, read in this order so common classes get small
//! ids): NYU40, ScanNet200, the ScanNet raw categories, 3RScan's 528 classes, RIO27, 3DSSG's 160
//! classes, FM-Fusion's closed and open-set tags, and the RAM tags relevant indoors. Every name
//! is normalised ([`normalise_label`]) and kept once, at its first appearance.
//!
//! "Relevant indoors" for the 4,585 RAM tags (which include "3D CG rendering" and "abacus") is
//! decided by the sentence encoder: a RAM tag is kept when its embedding has cosine ≥
//! [`RAM_INDOOR_COSINE`] with at least one label of the indoor lists above.

use std::path::Path;

use anyhow::{Context, Result};

use crate::embed::{LabelEmbedder, cosine};
use crate::labels::normalise_label;

/// Cosine to the nearest indoor class above which a RAM tag joins the vocabulary.
pub const RAM_INDOOR_COSINE: f32 = 0.8;

/// `(file, column)` of every indoor list; column `None` for one label per line, else the
/// tab-separated column of a file with a header row.
const INDOOR_LISTS: &[(&str, &[usize])] = &[
    ("nyu40_classes.tsv", &[1]),
    ("scannet200_classes.tsv", &[1]),
    ("scannetv2-labels.combined.tsv", &[1, 2, 7]),
    ("3rscan_v2_classes_mapping.tsv", &[1, 3]),
    ("rio27_classes.tsv", &[1]),
    ("3dssg_160_classes.txt", &[]),
    ("fm_fusion_closed_scannet20.txt", &[]),
    ("fm_fusion_openset_tags.txt", &[]),
];
/// The RAM tag list (one tag per line).
const RAM_LIST: &str = "ram_tag_list.txt";

fn push_unique(out: &mut Vec<String>, seen: &mut std::collections::HashSet<String>, raw: &str) {
    let name = normalise_label(raw);
    if !name.is_empty() && name != "-" && seen.insert(name.clone()) {
        out.push(name);
    }
}

/// Labels of the indoor lists in `dir`, normalised, deduplicated, in source order.
pub fn indoor_labels(dir: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (file, columns) in INDOOR_LISTS {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        for (n, line) in text.lines().enumerate() {
            if columns.is_empty() {
                push_unique(&mut out, &mut seen, line);
                continue;
            }
            if n == 0 {
                continue; // header row
            }
            let fields: Vec<&str> = line.split('\t').collect();
            for &c in *columns {
                let field = fields.get(c).with_context(|| {
                    format!("{}:{}: no column {c} (tab-separated)", path.display(), n + 1)
                })?;
                push_unique(&mut out, &mut seen, field);
            }
        }
    }
    Ok(out)
}

/// The whole vocabulary and the embedding of every label in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Vocabulary {
    /// Label names by id.
    pub names: Vec<String>,
    /// Sentence embedding of each label.
    pub embeddings: Vec<Vec<f32>>,
}

/// Builds the vocabulary from `dir` and embeds it (≈ 6,000 labels, about half a minute).
/// `extra` labels (those of training data) are appended when missing.
pub fn build(dir: &Path, embedder: &LabelEmbedder, extra: &[&str]) -> Result<Vocabulary> {
    let mut names = indoor_labels(dir)?;
    let mut seen: std::collections::HashSet<String> = names.iter().cloned().collect();
    for e in extra {
        push_unique(&mut names, &mut seen, e);
    }
    let mut embeddings = embed_all(embedder, &names)?;
    let path = dir.join(RAM_LIST);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut ram = Vec::new();
    for line in text.lines() {
        let name = normalise_label(line);
        if !name.is_empty() && !seen.contains(&name) {
            seen.insert(name.clone());
            ram.push(name);
        }
    }
    let indoor = embeddings.len();
    for (name, e) in ram.iter().zip(embed_all(embedder, &ram)?) {
        if embeddings[..indoor].iter().any(|x| cosine(x, &e) >= RAM_INDOOR_COSINE) {
            names.push(name.clone());
            embeddings.push(e);
        }
    }
    Ok(Vocabulary { names, embeddings })
}

/// Embeds `names` in batches of 64.
fn embed_all(embedder: &LabelEmbedder, names: &[String]) -> Result<Vec<Vec<f32>>> {
    let mut out = Vec::with_capacity(names.len());
    for chunk in names.chunks(64) {
        let refs: Vec<&str> = chunk.iter().map(String::as_str).collect();
        out.extend(embedder.embed(&refs)?);
    }
    Ok(out)
}

impl Vocabulary {
    /// Writes the embeddings as little-endian f32, `names.len() × dim`, and returns the bytes'
    /// SHA-256 in hex (recorded in the weights).
    pub fn embedding_bytes(&self) -> Vec<u8> {
        self.embeddings.iter().flatten().flat_map(|v| v.to_le_bytes()).collect()
    }
}
