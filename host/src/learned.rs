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
//! The MCU only ever sees the resulting ids.

use std::path::Path;

use anyhow::{Context, Result};
use sgreg_core::graph::LabelClasses;
use sgreg_weights::Model;

use crate::labels::{LabelVocabulary, normalise_label};

/// Label of last resort, in every table built from NYU40.
pub const FALLBACK_LABEL: &str = "otherprop";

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
}

impl LearnedModel {
    /// The weights that ship in `sgreg-weights`.
    pub fn shipped() -> Result<Self> {
        Self::new(sgreg_weights::shipped().context("the shipped weights are damaged")?)
    }

    /// Weights read from `path` (kept for the life of the process).
    pub fn from_file(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        Self::new(Model::parse(bytes).with_context(|| format!("{}", path.display()))?)
    }

    fn new(model: Model<'static>) -> Result<Self> {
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
        Ok(Self { model, vocabulary, classes, fallback })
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
