//! A per-point cache that costs memory only for the points asked about: a feature cloud of
//! 10–20 k points computes descriptors for a few thousand, and an `Option` per point of every
//! histogram kind was megabytes to zero (page faults showed in the profile) per cloud.

/// Values by point index, stored densely in the order they were first computed.
pub struct Memo<T> {
    /// Position in `values` per point, `u32::MAX` when not computed.
    slot: Vec<u32>,
    values: Vec<T>,
}

impl<T: Copy> Memo<T> {
    /// An empty cache for `len` points.
    pub fn new(len: usize) -> Self {
        Self { slot: vec![u32::MAX; len], values: Vec::new() }
    }

    /// The value of point `i`, when computed.
    pub fn get(&self, i: usize) -> Option<T> {
        self.values.get(self.slot[i] as usize).copied()
    }

    /// Stores the value of point `i`.
    pub fn set(&mut self, i: usize, value: T) {
        match self.values.get_mut(self.slot[i] as usize) {
            Some(v) => *v = value,
            None => {
                self.slot[i] = self.values.len() as u32;
                self.values.push(value);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remembers_what_was_set_and_nothing_else() {
        let mut memo = Memo::new(5);
        assert_eq!(memo.get(3), None);
        memo.set(3, [1.0f32; 2]);
        memo.set(0, [2.0; 2]);
        memo.set(3, [4.0; 2]);
        assert_eq!(memo.get(3), Some([4.0; 2]));
        assert_eq!(memo.get(0), Some([2.0; 2]));
        assert_eq!(memo.get(1), None);
    }
}
