//! The learned encoder on the host: the weights, the label table's vocabulary, and how a
//! scene's text labels become table ids.
//!
//! Label resolution (in this order; the first that names a table label wins):
//! 1. the normalised label itself;
//! 2. its singular (`chairs` → `chair`, `boxes` → `box`);
//! 3. its head noun, dropping leading words one at a time (`small office chair` →
//!    `office chair` → `chair`);
//! 4. [`FALLBACK_LABEL`] (NYU40's class for objects no list names).
//!
//! Before these rules, labels the table lacks can be *added* to it ([`LearnedModel::extend`]):
//! the label is embedded with all-MiniLM-L6-v2 and passed through the trained label branch
//! (`label-branch.safetensors`, shipped beside the weights) into a new int8 table row. Without
//! the model files the host says so and the rules above apply.
//!
//! The MCU only ever sees the resulting ids.

use std::path::Path;

use anyhow::{Context, Result};
use sgreg_core::graph::LabelClasses;
use sgreg_weights::Model;

use crate::labels::{LabelVocabulary, normalise_label};

/// Label of last resort, in every table built from NYU40.
pub const FALLBACK_LABEL: &str = "otherprop";

/// File name of the label branch `sgreg train` writes beside the weights.
pub const LABEL_BRANCH_FILE: &str = "label-branch.safetensors";

/// The shipped label branch (f16).
static SHIPPED_LABEL_BRANCH: &[u8] = include_bytes!("../../weights/data/label-branch.safetensors");

/// How a scene label was mapped to a table label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resolution {
    /// The label is in the table.
    Exact,
    /// Its singular or head noun is.
    Related,
    /// Mapped to [`FALLBACK_LABEL`].
    Fallback,
}

/// Weights plus the vocabulary of their label table.
#[derive(Debug, Clone)]
pub struct LearnedModel {
    /// The parsed weights.
    pub model: Model<'static>,
    /// Label names of the table, by id.
    pub vocabulary: LabelVocabulary,
    /// Floors, walls and ceilings of the table.
    pub classes: LabelClasses,
    fallback: u16,
    blob: &'static [u8],
    branch: Option<&'static [u8]>,
}

impl LearnedModel {
    /// The weights that ship in `sgreg-weights`.
    pub fn shipped() -> Result<Self> {
        Self::new(sgreg_weights::SHIPPED, Some(SHIPPED_LABEL_BRANCH))
    }

    /// Weights read from `path` (kept for the life of the process), with the label branch
    /// beside it when there is one.
    pub fn from_file(path: &Path) -> Result<Self> {
        let leak = |bytes: Vec<u8>| -> &'static [u8] { Box::leak(bytes.into_boxed_slice()) };
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let branch = path.parent().map(|d| d.join(LABEL_BRANCH_FILE));
        let branch = branch.and_then(|p| std::fs::read(p).ok()).map(leak);
        Self::new(leak(bytes), branch).with_context(|| format!("{}", path.display()))
    }

    /// Also installs the fastest encoder kernels this CPU runs ([`crate::kernels`]; same bits).
    fn new(blob: &'static [u8], branch: Option<&'static [u8]>) -> Result<Self> {
        crate::kernels::install_fastest();
        let model = Model::parse(blob)?;
        sgreg_core::encode::check_dims(&model)
            .map_err(|e| anyhow::anyhow!("weights do not fit this build: {e}"))?;
        let mut vocabulary = LabelVocabulary::new();
        for name in model.names.iter() {
            vocabulary.id_or_insert(name)?;
        }
        let fallback = vocabulary
            .id(FALLBACK_LABEL)
            .with_context(|| format!("the label table has no {FALLBACK_LABEL:?}"))?;
        let classes = vocabulary.classes();
        Ok(Self { model, vocabulary, classes, fallback, blob, branch })
    }

    /// Adds every label of `labels` the table lacks (after normalisation) as a new table row:
    /// sentence embedding → label branch → x⁰ label contribution → int8. Returns the labels
    /// added. Fails when there is no label branch or the encoder fails.
    pub fn extend(
        &mut self,
        labels: &[&str],
        embedder: &crate::embed::LabelEmbedder,
    ) -> Result<Vec<String>> {
        let mut missing: Vec<String> = labels
            .iter()
            .map(|l| normalise_label(l))
            .filter(|l| !l.is_empty() && self.vocabulary.id(l).is_none())
            .collect();
        missing.sort();
        missing.dedup();
        if missing.is_empty() {
            return Ok(missing);
        }
        let branch =
            self.branch.context("these weights have no label branch to add labels with")?;
        let refs: Vec<&str> = missing.iter().map(String::as_str).collect();
        let embeddings = embedder.embed(&refs)?;
        let rows = label_rows(branch, &embeddings, self.model.dims.x0_scale)?;
        let blob = sgreg_weights::write::with_extra_labels(self.blob, &missing, &rows)
            .map_err(|e| anyhow::anyhow!("extending the label table: {e}"))?;
        *self = Self::new(Box::leak(blob.into_boxed_slice()), Some(branch))?;
        Ok(missing)
    }
}

/// int8 label-table rows of `embeddings` through the label branch saved in `branch`.
fn label_rows(branch: &[u8], embeddings: &[Vec<f32>], x0_scale: f32) -> Result<Vec<Vec<i8>>> {
    let device = candle_core::Device::Cpu;
    let dim = embeddings.first().map_or(0, Vec::len);
    let flat: Vec<f32> = embeddings.iter().flatten().copied().collect();
    let e = candle_core::Tensor::from_vec(flat, (embeddings.len(), dim), &device)?;
    crate::model::net::LabelBranch::load(branch, &device)?.table_rows(&e, x0_scale)
}

impl LearnedModel {
    /// The weights file the current model was parsed from (extended labels included).
    pub fn blob(&self) -> &'static [u8] {
        self.blob
    }

    /// The table id of a scene label, and how it was found.
    pub fn resolve(&self, label: &str) -> (u16, Resolution) {
        let name = normalise_label(label);
        if let Some(id) = self.vocabulary.id(&name) {
            return (id, Resolution::Exact);
        }
        let mut words: Vec<&str> = name.split(' ').collect();
        while !words.is_empty() {
            let phrase = words.join(" ");
            for candidate in [phrase.strip_suffix("es"), phrase.strip_suffix('s'), Some(&phrase)]
                .into_iter()
                .flatten()
            {
                if let Some(id) = self.vocabulary.id(candidate) {
                    return (id, Resolution::Related);
                }
            }
            words.remove(0);
        }
        (self.fallback, Resolution::Fallback)
    }
}
