//! Which label ids are floors, walls and ceilings: the classes the edge rule treats specially.

/// Most label ids one class can hold.
pub const MAX_CLASS_LABELS: usize = 16;

/// Label ids of the special classes of DESIGN §3. Decided by exact label names, never by
/// substring tests ("floor lamp" is not a floor).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LabelClasses {
    /// Floors and carpets: no object–object edges, every object links to its nearest one.
    pub floor: heapless::Vec<u16, MAX_CLASS_LABELS>,
    /// Walls: their radius is fixed at [`super::edges::WALL_RADIUS_M`].
    pub wall: heapless::Vec<u16, MAX_CLASS_LABELS>,
    /// Ceilings: dropped, they take no edges.
    pub ceiling: heapless::Vec<u16, MAX_CLASS_LABELS>,
}

/// Exact label names of each special class; [`ClassNames::DEFAULT`] is what sgreg uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClassNames<'a> {
    /// Names of floor-like labels.
    pub floor: &'a [&'a str],
    /// Names of wall labels.
    pub wall: &'a [&'a str],
    /// Names of ceiling labels.
    pub ceiling: &'a [&'a str],
}

impl ClassNames<'static> {
    /// The names used by the label lists of the field (NYU40, ScanNet200, 3RScan, FM-Fusion),
    /// lower case with spaces.
    pub const DEFAULT: Self = Self {
        floor: &["floor", "carpet", "rug", "floor mat"],
        wall: &["wall"],
        ceiling: &["ceiling"],
    };
}

impl LabelClasses {
    /// Finds the label ids of each class in `vocabulary` (label id = position), by exact,
    /// ASCII-case-insensitive name. Labels beyond [`MAX_CLASS_LABELS`] per class are ignored.
    pub fn from_vocabulary(vocabulary: &[&str], names: &ClassNames<'_>) -> Self {
        Self::from_labels(vocabulary.iter().copied(), names)
    }

    /// [`Self::from_vocabulary`] over any sequence of label names (id = position).
    pub fn from_labels<'a>(
        vocabulary: impl IntoIterator<Item = &'a str>,
        names: &ClassNames<'_>,
    ) -> Self {
        let mut classes = Self::default();
        for (id, label) in vocabulary.into_iter().enumerate() {
            let Ok(id) = u16::try_from(id) else { break };
            let is = |set: &[&str]| set.iter().any(|n| n.eq_ignore_ascii_case(label.trim()));
            // A full class list drops further ids: 16 synonyms per class is far beyond use.
            if is(names.floor) {
                let _ = classes.floor.push(id);
            }
            if is(names.wall) {
                let _ = classes.wall.push(id);
            }
            if is(names.ceiling) {
                let _ = classes.ceiling.push(id);
            }
        }
        classes
    }

    /// True when `label` is a floor-like label.
    pub fn is_floor(&self, label: u16) -> bool {
        self.floor.contains(&label)
    }

    /// True when `label` is a wall.
    pub fn is_wall(&self, label: u16) -> bool {
        self.wall.contains(&label)
    }

    /// True when `label` is a ceiling.
    pub fn is_ceiling(&self, label: u16) -> bool {
        self.ceiling.contains(&label)
    }
}
