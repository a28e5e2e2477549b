//! Label names ↔ the `u16` label ids the core works with.

use std::collections::HashMap;

/// Normalises a label the way every vocabulary of the field is compared: trimmed, lower case,
/// underscores as spaces, runs of spaces collapsed (`"Trash_Can "` → `"trash can"`).
pub fn normalise_label(label: &str) -> String {
    label.replace('_', " ").split_whitespace().collect::<Vec<_>>().join(" ").to_lowercase()
}

/// A growing table of label names; a label's id is its position.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LabelVocabulary {
    names: Vec<String>,
    ids: HashMap<String, u16>,
}

/// The vocabulary holds the most labels a `u16` can name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("label vocabulary is full ({} labels) and cannot take {label:?}", u16::MAX as usize + 1)]
pub struct VocabularyFull {
    /// The label that did not fit.
    pub label: String,
}

impl LabelVocabulary {
    /// An empty vocabulary.
    pub fn new() -> Self {
        Self::default()
    }

    /// The id of `label` (normalised), adding it when new.
    pub fn id_or_insert(&mut self, label: &str) -> Result<u16, VocabularyFull> {
        let name = normalise_label(label);
        if let Some(&id) = self.ids.get(&name) {
            return Ok(id);
        }
        let id =
            u16::try_from(self.names.len()).map_err(|_| VocabularyFull { label: name.clone() })?;
        self.names.push(name.clone());
        self.ids.insert(name, id);
        Ok(id)
    }

    /// The id of `label` (normalised), if known.
    pub fn id(&self, label: &str) -> Option<u16> {
        self.ids.get(&normalise_label(label)).copied()
    }

    /// The name of label `id`.
    pub fn name(&self, id: u16) -> Option<&str> {
        self.names.get(usize::from(id)).map(String::as_str)
    }

    /// All names, by id.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.names.iter().map(String::as_str)
    }

    /// The core's special label classes (floors, walls, ceilings) of this vocabulary.
    pub fn classes(&self) -> sgreg_core::graph::LabelClasses {
        let names: Vec<&str> = self.names().collect();
        sgreg_core::graph::LabelClasses::from_vocabulary(
            &names,
            &sgreg_core::graph::ClassNames::DEFAULT,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_normalised_before_lookup() {
        assert_eq!(normalise_label("  Trash_Can  bin "), "trash can bin");
        let mut v = LabelVocabulary::new();
        let a = v.id_or_insert("Floor_Mat").unwrap();
        assert_eq!(v.id_or_insert("floor mat").unwrap(), a);
        assert_eq!(v.id("FLOOR MAT"), Some(a));
        assert_eq!(v.name(a), Some("floor mat"));
        assert_eq!(v.id("floor"), None);
    }

    #[test]
    fn classes_come_from_exact_names() {
        let mut v = LabelVocabulary::new();
        for l in ["floor lamp", "wall", "Floor", "ceiling", "wall cabinet"] {
            v.id_or_insert(l).unwrap();
        }
        let c = v.classes();
        assert_eq!(c.floor.as_slice(), &[2]);
        assert_eq!(c.wall.as_slice(), &[1]);
        assert_eq!(c.ceiling.as_slice(), &[3]);
    }
}
