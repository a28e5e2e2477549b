//! The int8 encoder: scene graph + triplets + weights → one int8 feature per node.

use sgreg_weights::{GeometryBlock, LayerId, Linear, Model};

use super::geometry::{Term, term};
use super::kernels;
use super::quant::{
    MATVEC_INPUTS, dot, pack_inputs, requantize_i8, round_i8, round_i16, rounding_divide_by_pot,
};
use super::sinusoid::{PER_SCALAR, TRIPLET_EMBEDDING};
use crate::graph::{SceneGraph, Triplets};
use crate::math::exp;

/// Width of x⁰.
pub const X0: usize = 64;
/// Width of each of q, k, v.
pub const QKV: usize = 64;
/// Node feature width d.
pub const FEATURE: usize = X0 + QKV;
/// Hidden width of the box MLP.
pub const BOX_HIDDEN: usize = 16;
/// Output width of the box MLP.
pub const BOX_DIM: usize = 8;
/// Geometric embedding of a triplet.
pub const GEOMETRY: usize = TRIPLET_EMBEDDING;

// The neighbour terms and the projection run through the 64-input kernel.
const _: () = assert!(X0 == MATVEC_INPUTS && QKV == MATVEC_INPUTS);

/// Why a graph could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum EncodeError {
    /// The weights were built for other dimensions than this core's.
    Dimensions,
    /// A node's label id has no row in the label table.
    UnknownLabel {
        /// The node's id.
        node: u16,
        /// Its label id.
        label: u16,
    },
    /// The triplets were built for another graph.
    TripletsMismatch,
    /// A lent triplet buffer is shorter than the triplets per node.
    TripletBuffer {
        /// Rows lent.
        rows: usize,
        /// Rows needed.
        needed: usize,
    },
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Dimensions => f.write_str("the weights' dimensions are not this core's"),
            Self::UnknownLabel { node, label } => {
                write!(f, "node {node}: label id {label} is not in the label table")
            }
            Self::TripletsMismatch => f.write_str("the triplets belong to another graph"),
            Self::TripletBuffer { rows, needed } => {
                write!(f, "the triplet buffer has {rows} rows, {needed} are needed")
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// One node's feature: `value_c · scale` is the projected feature `W x¹` (DESIGN §4).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Feature {
    /// int8 values.
    pub values: [i8; FEATURE],
    /// Real value of one unit (> 0; the largest |value| is 127 unless the feature is zero).
    pub scale: f32,
}

/// The features of a graph's nodes, in node order.
pub type NodeFeatures<const N: usize> = heapless::Vec<Feature, N>;

/// Checks that `model` has the dimensions this core's encoder is built for.
pub fn check_dims(model: &Model<'_>) -> Result<(), EncodeError> {
    let d = &model.dims;
    let ok = d.x0 == X0
        && d.qkv == QKV
        && d.feature == FEATURE
        && d.box_hidden == BOX_HIDDEN
        && d.box_dim == BOX_DIM
        && 6 * d.frequencies == GEOMETRY;
    if ok { Ok(()) } else { Err(EncodeError::Dimensions) }
}

/// Neighbour terms kept between anchors: a node's `TRIJ·x⁰ + bias` or `TRIK·x⁰` is needed by
/// every anchor it neighbours, and recomputing one costs 192 × 64 multiply-adds, but keeping
/// them for all nodes costs 1.5 KB per node. A small cache (Belady replacement: the anchors to
/// come are known) keeps the memory fixed; the values are exact integers, so hits and misses
/// give the same bits. On the 40-node floor scene 12 entries miss 98 times (8: 117, 16: 89; 73
/// are the first uses) for 9 KB, which still fits the Netduino's 96 KiB budget.
pub const NEIGHBOUR_CACHE: usize = 12;

/// One row of the triplet buffer: q ‖ k ‖ v of one triplet of the current anchor, int32
/// accumulators while they are summed, then the bits of their f32 values (one buffer for
/// both, no second copy).
pub type TripletRow = [i32; 3 * QKV];

/// Buffers of one encoding of a graph of up to `N` nodes with up to `K` triplets per node and
/// a neighbour-term cache of `C ≥ 1` entries (0 does not build): 64 B per node plus ≈ 0.9 KB
/// per triplet slot and 0.8 KB per cache entry; put it in a `static` on firmware.
#[derive(Debug, Clone)]
pub struct EncoderScratch<const N: usize, const K: usize, const C: usize = NEIGHBOUR_CACHE> {
    state: EncoderState<N, K, C>,
    /// The triplet buffer, [`K`] rows.
    qkv: [TripletRow; K],
}

/// [`EncoderScratch`] without its triplet buffer, with a neighbour-term cache of `C`
/// entries: for a caller that lends the triplet buffer from memory it needs only later (the
/// device workspace lends its score matrix) and spends what that saves on a larger cache.
#[derive(Debug, Clone)]
pub struct EncoderState<const N: usize, const K: usize, const C: usize = NEIGHBOUR_CACHE> {
    x0: [[i8; X0]; N],
    neighbours: NeighbourCache<C>,
    geometry: AnchorGeometry<K>,
    attention: [f32; K],
}

/// Which projection of a neighbour's x⁰ a term holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    /// `TRIJ·x⁰ + bias`: the node as a triplet's first neighbour `j`.
    First,
    /// `TRIK·x⁰`: the node as a triplet's second neighbour `k`.
    Second,
}

/// `C` neighbour terms with their keys and next uses.
#[derive(Debug, Clone)]
struct NeighbourCache<const C: usize> {
    /// Entries in use, 1..=C; 0 (the default) for all of them, so a zeroed scratch is a valid
    /// one (on firmware it then sits in .bss, not in .data and flash).
    limit: usize,
    /// `2 · node + side + 1` of each entry, 0 when empty (one integer compare per entry).
    keys: [u32; C],
    /// Entries filled since [`Self::clear`]: they fill in order and are only ever replaced,
    /// so the empty ones are those from `filled` on (unused, 0, while every (node, side) has
    /// its own entry).
    filled: usize,
    /// The next anchor after the entry's last fetch that needs it (`usize::MAX − 1`: none).
    next: [usize; C],
    terms: [[i32; 3 * QKV]; C],
}

impl<const C: usize> NeighbourCache<C> {
    const fn new() -> Self {
        // Every fetch needs an entry: a cache of none is a build error, not a panic.
        const { assert!(C > 0, "the neighbour-term cache needs at least one entry") };
        Self { limit: 0, keys: [0; C], filled: 0, next: [0; C], terms: [[0; 3 * QKV]; C] }
    }

    fn clear(&mut self) {
        self.keys = [0; C];
        self.filled = 0;
    }

    /// The terms of `node` on `side`, computed from its x⁰ when not cached. With at least
    /// two entries per node of the graph, each (node, side) has its own entry and nothing is
    /// replaced. Otherwise a miss replaces the entry whose next use is furthest ahead
    /// (Belady's rule: the anchors to come are known), the first such entry on ties:
    /// deterministic. Each fetch records the entry's next use, so a miss compares stored
    /// numbers instead of rescanning the triplets (an entry not yet fetched by the current
    /// anchor but needed by it has next use = anchor).
    fn get<const N: usize, const K: usize>(
        &mut self,
        node: usize,
        side: Side,
        x0: &[i8; X0],
        model: &Model<'_>,
        anchor: usize,
        triplets: &Triplets<N, K>,
    ) -> &[i32; 3 * QKV] {
        let entries = if self.limit == 0 { C } else { self.limit.min(C) };
        // Node indices fit u32 by far (graphs hold at most u16::MAX + 1 nodes).
        let key = (2 * node as u32 + u32::from(side == Side::Second)).wrapping_add(1);
        let filled = self.filled.min(entries);
        // With room for every (node, side) of the graph (the host's cache), each has its own
        // entry, `2 · node + side`: no search, and nothing is ever replaced.
        let own_entry = (entries >= 2 * triplets.node_count())
            .then(|| 2 * node + usize::from(side == Side::Second));
        let hit = match own_entry {
            Some(entry) => self.keys.get(entry).is_some_and(|&k| k == key).then_some(entry),
            None => self.keys.get(..filled).and_then(|keys| keys.iter().position(|&k| k == key)),
        };
        let entry = match hit {
            Some(entry) => entry,
            None => {
                // Its own entry, or an empty entry if there is one, else the first whose next
                // use is furthest.
                let entry = if let Some(entry) = own_entry.filter(|&e| e < entries) {
                    entry
                } else if filled < entries {
                    self.filled = filled + 1;
                    filled
                } else {
                    let mut entry = 0;
                    let mut furthest = 0;
                    for (e, &next) in self.next.iter().enumerate().take(entries) {
                        if next > furthest {
                            (entry, furthest) = (e, next);
                        }
                    }
                    entry
                };
                self.keys[entry] = key;
                // The bias is added once per triplet: with the first neighbour's term.
                let layer =
                    model.layer(if side == Side::First { LayerId::TriJ } else { LayerId::TriK });
                let terms = &mut self.terms[entry];
                kernels::matvec_64(layer.weights(), &pack_inputs(x0), terms);
                if side == Side::First {
                    for (t, bias) in terms.iter_mut().zip(layer.biases()) {
                        *t = t.wrapping_add(i32::from_le_bytes(*bias));
                    }
                }
                entry
            }
        };
        // Next uses only matter once every entry is taken: not when the cache has room for
        // every (node, side) of the graph.
        if entries < 2 * triplets.node_count() {
            let uses = |a: usize| {
                triplets.of(a).iter().any(|t| {
                    let end = if side == Side::First { t.j } else { t.k };
                    usize::from(end) == node
                })
            };
            self.next[entry] =
                (anchor + 1..triplets.node_count()).find(|&a| uses(a)).unwrap_or(usize::MAX - 1);
        }
        &self.terms[entry]
    }
}

/// The geometric inputs of the current anchor's triplets.
#[derive(Debug, Clone)]
struct AnchorGeometry<const K: usize> {
    /// The `cos_xy` term of each triplet.
    cos: [Term; K],
    /// Distinct first neighbours with their `d_ij` term.
    first: [(usize, Term); K],
    /// Distinct second neighbours with their `d_ik` term.
    second: [(usize, Term); K],
    /// Index into `first` of each triplet's `j`.
    slot_j: [usize; K],
    /// Index into `second` of each triplet's `k`.
    slot_k: [usize; K],
}

impl<const K: usize> AnchorGeometry<K> {
    const fn new() -> Self {
        Self {
            cos: [Term::Exact([0; PER_SCALAR]); K],
            first: [(0, Term::Exact([0; PER_SCALAR])); K],
            second: [(0, Term::Exact([0; PER_SCALAR])); K],
            slot_j: [0; K],
            slot_k: [0; K],
        }
    }
}

/// The slot of `node` in `slots[..*used]`, adding it with its `term` when new (at most K
/// distinct nodes: one per triplet).
fn slot_of<const K: usize>(
    node: usize,
    term: impl FnOnce() -> Term,
    slots: &mut [(usize, Term); K],
    used: &mut usize,
) -> usize {
    if let Some(at) = slots.iter().take(*used).position(|(n, _)| *n == node) {
        return at;
    }
    let at = *used;
    if let Some(slot) = slots.get_mut(at) {
        *slot = (node, term());
        *used += 1;
    }
    at
}

impl<const N: usize, const K: usize, const C: usize> Default for EncoderScratch<N, K, C> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const K: usize, const C: usize> EncoderScratch<N, K, C> {
    /// Zeroed buffers.
    pub const fn new() -> Self {
        Self { state: EncoderState::new(), qkv: [[0; 3 * QKV]; K] }
    }

    /// Uses only `entries` (clamped to 1..=C) of the neighbour-term cache:
    /// fewer entries mean more recomputation, never other results (the tests use it to show
    /// exactly that).
    pub fn limit_neighbour_cache(&mut self, entries: usize) {
        self.state.limit_neighbour_cache(entries);
    }
}

impl<const N: usize, const K: usize, const C: usize> Default for EncoderState<N, K, C> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const K: usize, const C: usize> EncoderState<N, K, C> {
    /// Zeroed buffers.
    pub const fn new() -> Self {
        Self {
            x0: [[0; X0]; N],
            neighbours: NeighbourCache::new(),
            geometry: AnchorGeometry::new(),
            attention: [0.0; K],
        }
    }

    /// Uses only `entries` (clamped to 1..=C) of the neighbour-term cache.
    pub fn limit_neighbour_cache(&mut self, entries: usize) {
        self.neighbours.limit = entries.clamp(1, C.max(1));
    }
}

/// A small int8 layer of the box path, its rows and per-channel constants as slices of the
/// weights (read through them in one pass; reading each constant by channel index, with its
/// bounds check, cost as much as the multiply-adds).
struct SmallLayer<'a, const I: usize> {
    rows: &'a [[u8; I]],
    biases: &'a [[u8; 4]],
    multipliers: &'a [[u8; 4]],
    shifts: &'a [u8],
}

impl<'a, const I: usize> SmallLayer<'a, I> {
    fn new(layer: &Linear<'a>) -> Self {
        Self {
            // A parsed model has every row (its shapes are checked against its dimensions, and
            // those by `check_dims`); missing rows would leave their outputs at 0.
            rows: layer.weights().as_chunks::<I>().0,
            biases: layer.biases(),
            multipliers: layer.multipliers(),
            shifts: layer.shifts(),
        }
    }

    /// Requantized outputs over integer `inputs` plus the bias, into `out`.
    fn apply<const O: usize>(&self, inputs: &[i32; I], out: &mut [i8; O], relu: bool) {
        let constants = self.biases.iter().zip(self.multipliers).zip(self.shifts);
        for ((o, row), ((bias, multiplier), &shift)) in out.iter_mut().zip(self.rows).zip(constants)
        {
            let acc = i32::from_le_bytes(*bias).wrapping_add(dot(row, inputs.iter().copied()));
            let v = requantize_i8(acc, i32::from_le_bytes(*multiplier), shift as i8);
            *o = if relu { v.max(0) } else { v };
        }
    }
}

/// The box path: extent → `BOX1` (ReLU) → `BOX2` → `X0BX`.
struct BoxPath<'a> {
    box_1: SmallLayer<'a, 3>,
    box_2: SmallLayer<'a, BOX_HIDDEN>,
    x0_box: SmallLayer<'a, BOX_DIM>,
}

impl<'a> BoxPath<'a> {
    fn new(model: &Model<'a>) -> Self {
        Self {
            box_1: SmallLayer::new(model.layer(LayerId::Box1)),
            box_2: SmallLayer::new(model.layer(LayerId::Box2)),
            x0_box: SmallLayer::new(model.layer(LayerId::X0Box)),
        }
    }
}

/// Encodes every node of `graph` with the triplets built from it.
///
/// Deterministic: integer layers are exact, and the float steps run in a fixed order.
pub fn encode<const N: usize, const K: usize, const C: usize>(
    graph: &SceneGraph<N>,
    triplets: &Triplets<N, K>,
    model: &Model<'_>,
    scratch: &mut EncoderScratch<N, K, C>,
) -> Result<NodeFeatures<N>, EncodeError> {
    let mut features = NodeFeatures::new();
    encode_into(graph, triplets, model, scratch, &mut features)?;
    Ok(features)
}

/// [`encode`] into `features` (cleared first; 8.4 KB for 64 nodes, so no copy on a small
/// stack). On error `features` is empty.
pub fn encode_into<const N: usize, const K: usize, const C: usize>(
    graph: &SceneGraph<N>,
    triplets: &Triplets<N, K>,
    model: &Model<'_>,
    scratch: &mut EncoderScratch<N, K, C>,
    features: &mut NodeFeatures<N>,
) -> Result<(), EncodeError> {
    encode_with_rows(graph, triplets, model, &mut scratch.state, &mut scratch.qkv, features)
}

/// [`encode_into`] with the triplet buffer lent by the caller: `rows` needs at least `K`
/// rows (else [`EncodeError::TripletBuffer`]); its contents on return are scratch.
pub fn encode_with_rows<const N: usize, const K: usize, const C: usize>(
    graph: &SceneGraph<N>,
    triplets: &Triplets<N, K>,
    model: &Model<'_>,
    scratch: &mut EncoderState<N, K, C>,
    rows: &mut [TripletRow],
    features: &mut NodeFeatures<N>,
) -> Result<(), EncodeError> {
    features.clear();
    check_dims(model)?;
    if triplets.node_count() != graph.len() {
        return Err(EncodeError::TripletsMismatch);
    }
    let Some(qkv) = rows.get_mut(..K) else {
        return Err(EncodeError::TripletBuffer { rows: rows.len(), needed: K });
    };
    let nodes = graph.nodes();
    let box_path = BoxPath::new(model);
    for (node, x0) in nodes.iter().zip(scratch.x0.iter_mut()) {
        initial_feature(node, model, &box_path, x0)?;
    }
    scratch.neighbours.clear();
    // Real value of one unit of each triplet accumulator channel (the three blocks share it).
    let tri_j = model.layer(LayerId::TriJ);
    let units: [f32; 3 * QKV] =
        core::array::from_fn(|c| model.dims.x0_scale * tri_j.weight_scale(c));
    let projection = Projection::new(model);
    for i in 0..nodes.len() {
        let message = attend(i, graph, triplets, model, &units, scratch, qkv)?;
        let Some(x0) = scratch.x0.get(i) else { break };
        // `features` holds at most N and the graph at most N nodes.
        let _ = features.push(projection.apply(x0, &message));
    }
    Ok(())
}

/// x⁰ = label table row + X0BX · box MLP(extent).
fn initial_feature(
    node: &crate::graph::Node,
    model: &Model<'_>,
    box_path: &BoxPath<'_>,
    x0: &mut [i8; X0],
) -> Result<(), EncodeError> {
    let row = model
        .labels
        .row(node.label)
        .ok_or(EncodeError::UnknownLabel { node: node.id, label: node.label })?;
    let extent_unit = model.dims.extent_scale;
    let extent: [i32; 3] =
        core::array::from_fn(|d| i32::from(round_i16(node.extent[d] / extent_unit)));
    let mut hidden = [0i8; BOX_HIDDEN];
    box_path.box_1.apply(&extent, &mut hidden, true);
    let mut box_feature = [0i8; BOX_DIM];
    box_path.box_2.apply(&hidden.map(i32::from), &mut box_feature, false);
    let mut box_part = [0i8; X0];
    box_path.x0_box.apply(&box_feature.map(i32::from), &mut box_part, false);
    for ((x, &label_part), box_part) in x0.iter_mut().zip(row).zip(box_part) {
        *x = (i16::from(label_part as i8) + i16::from(box_part)).clamp(-128, 127) as i8;
    }
    Ok(())
}

/// The message of anchor `i`: single-head attention among its triplets, then the mean.
fn attend<const N: usize, const K: usize, const C: usize>(
    i: usize,
    graph: &SceneGraph<N>,
    triplets: &Triplets<N, K>,
    model: &Model<'_>,
    units: &[f32; 3 * QKV],
    scratch: &mut EncoderState<N, K, C>,
    qkv: &mut [TripletRow],
) -> Result<[i16; QKV], EncodeError> {
    let tri_g = model.layer(LayerId::TriG);
    let shift_g = u32::from(model.dims.shift_g);
    let g_unit = model.dims.x0_scale / (1u32 << shift_g) as f32;
    let table = model.geometry.as_ref();
    let own = triplets.of(i);
    let count = own.len().min(K);
    // The geometric term splits by input block: `cos` belongs to the triplet, while `d_ij` and
    // `d_ik` depend on one neighbour only, so their terms are evaluated once per distinct
    // neighbour in that slot. Then the passes below add them into each triplet's row.
    let geometry = &mut scratch.geometry;
    let (mut distinct_j, mut distinct_k) = (0usize, 0usize);
    for (at, t) in own.iter().take(count).enumerate() {
        let (j, k) = (usize::from(t.j), usize::from(t.k));
        let shape = t.geometry(graph, i).ok_or(EncodeError::TripletsMismatch)?;
        geometry.cos[at] = term(table, GeometryBlock::Cos, shape.cos_xy, g_unit);
        let first = || term(table, GeometryBlock::FirstDistance, shape.d_ij, g_unit);
        geometry.slot_j[at] = slot_of(j, first, &mut geometry.first, &mut distinct_j);
        let second = || term(table, GeometryBlock::SecondDistance, shape.d_ik, g_unit);
        geometry.slot_k[at] = slot_of(k, second, &mut geometry.second, &mut distinct_k);
    }
    // Pass 1, first neighbour by first neighbour: its distance term plus its x⁰ terms, plus
    // the cosine term of each of its triplets, start those triplets' accumulators.
    // Pass 2, second neighbour by second neighbour: its distance term plus its x⁰ terms complete
    // each of its triplets' accumulators, which are then stored as f32 at their channel's
    // scale (wrapping integer sums until then, so the order does not matter). The two loops
    // share their first lines by hand: a shared closure returning the row cost 0.3 M
    // instructions on the floor scene (Cortex-M4).
    let geometry = &scratch.geometry;
    for (slot, (node, distance)) in geometry.first.iter().enumerate().take(distinct_j) {
        let x0 = scratch.x0.get(*node).ok_or(EncodeError::TripletsMismatch)?;
        let terms = scratch.neighbours.get(*node, Side::First, x0, model, i, triplets);
        let block = GeometryBlock::FirstDistance;
        let mut row = [0i32; 3 * QKV];
        distance.source(table, block).write_row_plus(tri_g, block, shift_g, terms, &mut row);
        let triplets_of_slot = qkv.iter_mut().zip(&geometry.cos).zip(&geometry.slot_j);
        for ((acc, cos), _) in triplets_of_slot.take(count).filter(|(_, s)| **s == slot) {
            cos.source(table, GeometryBlock::Cos).write_row_plus(
                tri_g,
                GeometryBlock::Cos,
                shift_g,
                &row,
                acc,
            );
        }
    }
    for (slot, (node, distance)) in geometry.second.iter().enumerate().take(distinct_k) {
        let x0 = scratch.x0.get(*node).ok_or(EncodeError::TripletsMismatch)?;
        let terms = scratch.neighbours.get(*node, Side::Second, x0, model, i, triplets);
        let block = GeometryBlock::SecondDistance;
        let mut row = [0i32; 3 * QKV];
        distance.source(table, block).write_row_plus(tri_g, block, shift_g, terms, &mut row);
        for (acc, _) in
            qkv.iter_mut().zip(&geometry.slot_k).take(count).filter(|(_, s)| **s == slot)
        {
            for ((a, r), unit) in acc.iter_mut().zip(&row).zip(units) {
                *a = (a.wrapping_add(*r) as f32 * unit).to_bits() as i32;
            }
        }
    }
    let mut message = [0i16; QKV];
    if count == 0 {
        return Ok(message);
    }
    let inv_sqrt_d = 1.0 / libm::sqrtf(QKV as f32);
    // Column means of the row-softmax attention: m = Σ_t' w_t' v_t'.
    let weights = &mut scratch.attention[..count];
    weights.iter_mut().for_each(|w| *w = 0.0);
    let qkv = qkv.get(..count).unwrap_or(&[]);
    for query in qkv {
        let mut logits = [0.0f32; K];
        kernels::logits(query, qkv, inv_sqrt_d, &mut logits);
        let logits = &mut logits[..count];
        let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        // The exponentials first (a loop that vectorises), then their sum in order: the same
        // values and the same additions as one fused loop.
        for l in logits.iter_mut() {
            *l = exp(*l - max);
        }
        let total = logits.iter().fold(0.0f32, |t, l| t + l);
        for (w, l) in weights.iter_mut().zip(logits.iter()) {
            *w += l / total;
        }
    }
    let m_unit = model.dims.x0_scale / (1u32 << model.dims.shift_m) as f32;
    let inv_count = 1.0 / count as f32;
    // Triplet by triplet, all channels at once (a loop that vectorises; channel by channel it
    // read one value per 768-byte row): each channel still sums its triplets in order, from
    // 0.0, so the bits are those of the channel-by-channel loop.
    let mut sums = [0.0f32; QKV];
    for (w, slot) in weights.iter().zip(qkv) {
        let values = slot[2 * QKV..].iter();
        for (sum, v) in sums.iter_mut().zip(values) {
            *sum += w * f32::from_bits(*v as u32);
        }
    }
    for (m, sum) in message.iter_mut().zip(sums) {
        *m = round_i16(sum * inv_count / m_unit);
    }
    Ok(message)
}

/// `Σ a_i · b_i` over two int8 vectors.
#[inline]
fn dot_i8_i8(a: &[i8], b: &[i8]) -> i32 {
    let mut acc = 0i32;
    for (&x, &y) in a.iter().zip(b) {
        acc += i32::from(x) * i32::from(y);
    }
    acc
}

/// The projection's layers and per-channel constants, looked up once per encoding.
struct Projection<'a> {
    prj_0: Linear<'a>,
    prj_m: Linear<'a>,
    shift_m: u32,
    x0_scale: f32,
}

impl<'a> Projection<'a> {
    fn new(model: &Model<'a>) -> Self {
        Self {
            prj_0: *model.layer(LayerId::Prj0),
            prj_m: *model.layer(LayerId::PrjM),
            shift_m: u32::from(model.dims.shift_m),
            x0_scale: model.dims.x0_scale,
        }
    }

    /// `W x¹` for `x¹ = [x⁰ ‖ m]`, quantized with its own scale.
    fn apply(&self, x0: &[i8; X0], message: &[i16; QKV]) -> Feature {
        let (mut from_x0, mut from_m) = ([0i32; FEATURE], [0i32; FEATURE]);
        kernels::matvec_64(self.prj_0.weights(), &pack_inputs(x0), &mut from_x0);
        kernels::matvec_64(self.prj_m.weights(), &pack_inputs(message), &mut from_m);
        let mut real = [0.0f32; FEATURE];
        // The one bias of the projection is PRJ0's; both halves share its accumulator scale.
        let constants = self.prj_0.biases().iter().zip(self.prj_0.weight_scales());
        for (((r, &x), &m), (bias, scale)) in
            real.iter_mut().zip(&from_x0).zip(&from_m).zip(constants)
        {
            let from_m = rounding_divide_by_pot(m, self.shift_m);
            let acc = i32::from_le_bytes(*bias).wrapping_add(x).wrapping_add(from_m);
            *r = acc as f32 * (self.x0_scale * f32::from_le_bytes(*scale));
        }
        let peak = real.iter().fold(0.0f32, |m, v| m.max(libm::fabsf(*v)));
        let scale = if peak > 0.0 && peak.is_finite() { peak / 127.0 } else { 1.0 };
        Feature { values: real.map(|r| round_i8(r / scale)), scale }
    }
}

/// `S_ij = ⟨y_i, y_j⟩ / √d` of two feature sets into `scores` (rows: `src`).
pub fn feature_scores<const R: usize, const C: usize>(
    src: &[Feature],
    reference: &[Feature],
    scores: &mut crate::matching::ScoreMatrix<R, C>,
) -> Result<(), crate::matching::MatrixError> {
    feature_scores_by(src, reference.len(), |c| reference.get(c), scores)
}

/// [`feature_scores`] against `columns` reference features read through `reference` (for
/// features that stay where a message delivered them).
pub fn feature_scores_by<'f, const R: usize, const C: usize>(
    src: &[Feature],
    columns: usize,
    reference: impl Fn(usize) -> Option<&'f Feature>,
    scores: &mut crate::matching::ScoreMatrix<R, C>,
) -> Result<(), crate::matching::MatrixError> {
    scores.resize(src.len(), columns)?;
    let inv_sqrt_d = 1.0 / libm::sqrtf(FEATURE as f32);
    scores.fill_with(|r, c| match (src.get(r), reference(c)) {
        (Some(a), Some(b)) => {
            dot_i8_i8(&a.values, &b.values) as f32 * (a.scale * b.scale * inv_sqrt_d)
        }
        _ => 0.0,
    });
    Ok(())
}
