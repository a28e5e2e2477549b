//! `sgreg synth`: seeded, realistic indoor scene-graph pairs with their points.
//!
//! Each pair is one furnished room ([`room`]) whose surfaces are sampled into points, cut into
//! two views along a random horizontal direction with a controlled overlap band (as the real
//! ScanNet split pairs are), then spoiled the way real mapping spoils maps: centers and extents
//! from the visible part only, point noise, over- and under-segmentation, label confusion among
//! near-synonyms, missing and spurious nodes. The source view is moved by a random 4-DoF
//! transform and node ids are renumbered per view. Same seed, same bytes.

pub mod room;
mod write;

use std::collections::HashMap;

use nalgebra::{Point3, Rotation3, Translation3, Vector3};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub use write::write_pair_set;

use crate::metrics::Transform64;
use crate::scene::{Scene, SceneNode};
use room::{Object, Surface};

/// Knobs of the generator; defaults resemble the real ScanNet pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Seed of everything.
    pub seed: u64,
    /// Number of pairs.
    pub pairs: usize,
    /// Overlap bands, cycled through pair by pair (share of the room's points seen by both).
    pub overlaps: Vec<f32>,
    /// Standard deviation of point noise, metres.
    pub point_noise_m: f32,
    /// Surface sampling density, points per m².
    pub points_per_m2: f32,
    /// Chance that a long object is split into two nodes in a view.
    pub oversegment: f64,
    /// Chance that two close objects of one class merge into one node in a view.
    pub undersegment: f64,
    /// Chance that a node's label becomes a near-synonym in a view.
    pub label_confusion: f64,
    /// Chance that a node is missing from a view.
    pub missing: f64,
    /// Largest number of spurious clutter nodes added per view.
    pub max_spurious: usize,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            pairs: 16,
            overlaps: vec![0.15, 0.3, 0.5, 0.7],
            point_noise_m: 0.01,
            points_per_m2: 120.0,
            oversegment: 0.05,
            undersegment: 0.3,
            label_confusion: 0.08,
            missing: 0.04,
            max_spurious: 3,
        }
    }
}

/// Every label the generator can emit (room objects, synonyms, clutter): all are class names of
/// ScanNet200 or NYU40, lower case (a test checks this against the lists in `$SGREG_DATA/vocab`).
pub fn labels() -> Vec<&'static str> {
    let mut all: Vec<&'static str> = room::LABELS.to_vec();
    all.extend(SYNONYMS.iter().flat_map(|g| g.iter().copied()));
    all.extend(CLUTTER);
    all.sort_unstable();
    all.dedup();
    all
}

/// Labels a mapping system confuses with each other.
const SYNONYMS: &[&[&str]] = &[
    &["chair", "office chair", "armchair"],
    &["table", "desk", "coffee table"],
    &["cabinet", "bookshelf", "wardrobe", "shelf"],
    &["tv", "monitor"],
    &["nightstand", "cabinet"],
    &["sofa", "couch"],
    &["lamp", "light"],
];
/// Labels of spurious clutter.
const CLUTTER: &[&str] = &["otherprop", "box", "bag", "bottle", "clothes", "otherprop"];
/// Node admission rule of the real set: ≥ 60 points and ≥ 30 % of the object in the view.
const MIN_VIEW_POINTS: usize = 60;
const MIN_VIEW_SHARE: f32 = 0.3;

/// One generated pair.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthPair {
    /// Source view (moved by the inverse of `t_ref_src`).
    pub src: Scene,
    /// Reference view (in the room frame).
    pub reference: Scene,
    /// Ground truth.
    pub t_ref_src: Transform64,
    /// Node matches `(src_id, ref_id)` of objects seen in both views.
    pub matches: Vec<(u16, u16)>,
    /// The overlap band used.
    pub overlap: f32,
}

/// Generates `config.pairs` pairs.
pub fn generate(config: &SynthConfig) -> Vec<SynthPair> {
    (0..config.pairs)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(
                config.seed.wrapping_mul(1_000_003).wrapping_add(i as u64),
            );
            let overlap =
                config.overlaps.get(i % config.overlaps.len().max(1)).copied().unwrap_or(0.5);
            generate_pair(&mut rng, config, overlap)
        })
        .collect()
}

/// Points of every object: `(object index, point)`, room frame, noise added.
fn sample_points(
    rng: &mut ChaCha8Rng,
    objects: &[Object],
    config: &SynthConfig,
) -> Vec<(usize, Point3<f32>)> {
    let noise = Normal::new(0.0f32, config.point_noise_m.max(1e-6)).expect("positive sigma");
    let mut out = Vec::new();
    for (index, o) in objects.iter().enumerate() {
        // (face normal axis, sign, the two spanning sizes)
        let faces: Vec<(usize, f32)> = match o.surface {
            Surface::Top => vec![(2, 1.0)],
            Surface::Front => vec![(1, 1.0)],
            Surface::Solid => vec![(2, 1.0), (0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)],
        };
        let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), o.yaw);
        let center = Vector3::from(o.center);
        for (axis, sign) in faces {
            let spans: [usize; 2] = match axis {
                0 => [1, 2],
                1 => [0, 2],
                _ => [0, 1],
            };
            let area = o.size[spans[0]] * o.size[spans[1]];
            let n = ((area * config.points_per_m2) as usize).clamp(20, 4000);
            for _ in 0..n {
                let mut local = Vector3::zeros();
                local[axis] = sign * 0.5 * o.size[axis];
                for &s in &spans {
                    local[s] = rng.random_range(-0.5..0.5) * o.size[s];
                }
                let jitter = Vector3::new(noise.sample(rng), noise.sample(rng), noise.sample(rng));
                out.push((index, Point3::from(rotation * local + center + jitter)));
            }
        }
    }
    out
}

/// A node built from a set of points: center = mean, extent = box in the object's yaw frame.
fn node_from_points(id: u16, label: &str, yaw: f32, points: &[Point3<f32>]) -> SceneNode {
    let n = points.len().max(1) as f32;
    let mean = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let inverse = Rotation3::from_axis_angle(&Vector3::z_axis(), -yaw);
    let (mut lo, mut hi) = (Vector3::repeat(f32::MAX), Vector3::repeat(f32::MIN));
    for p in points {
        let local = inverse * (p.coords - mean);
        lo = lo.inf(&local);
        hi = hi.sup(&local);
    }
    let e = hi - lo;
    let (extent, yaw) = if e.y > e.x {
        (Vector3::new(e.y, e.x, e.z), yaw + std::f32::consts::FRAC_PI_2)
    } else {
        (e, yaw)
    };
    SceneNode {
        id,
        label: label.to_owned(),
        score: 1.0,
        center: Point3::from(mean),
        extent,
        yaw: Some(yaw),
    }
}

/// A node-to-be of one view: its label, yaw, points and which room object it stands for.
struct Proto {
    object: Option<usize>,
    label: String,
    yaw: f32,
    points: Vec<Point3<f32>>,
}

fn generate_pair(rng: &mut ChaCha8Rng, config: &SynthConfig, overlap: f32) -> SynthPair {
    let room = room::generate(rng);
    let points = sample_points(rng, &room.objects, config);
    // Cut along a random horizontal direction: view a keeps s ≤ q(½ + o/2), view b s ≥ q(½ − o/2).
    let angle = rng.random_range(0.0..std::f32::consts::TAU);
    let direction = Vector3::new(angle.cos(), angle.sin(), 0.0);
    let mut s: Vec<f32> = points.iter().map(|(_, p)| p.coords.dot(&direction)).collect();
    s.sort_by(f32::total_cmp);
    let quantile =
        |q: f32| s[((q.clamp(0.0, 1.0) * (s.len() - 1) as f32) as usize).min(s.len() - 1)];
    let (cut_a, cut_b) = (quantile(0.5 + 0.5 * overlap), quantile(0.5 - 0.5 * overlap));
    let totals = count_per_object(&points, room.objects.len());

    let mut views: Vec<Vec<Proto>> = Vec::new();
    for keep in [&(|v: f32| v <= cut_a) as &dyn Fn(f32) -> bool, &|v: f32| v >= cut_b] {
        let mut per_object: Vec<Vec<Point3<f32>>> = vec![Vec::new(); room.objects.len()];
        for (o, p) in &points {
            if keep(p.coords.dot(&direction)) {
                per_object[*o].push(*p);
            }
        }
        let mut protos = Vec::new();
        for (o, pts) in per_object.into_iter().enumerate() {
            let admitted = pts.len() >= MIN_VIEW_POINTS
                && pts.len() as f32 >= MIN_VIEW_SHARE * totals[o] as f32;
            if admitted && !rng.random_bool(config.missing) {
                let object = &room.objects[o];
                protos.push(Proto {
                    object: Some(o),
                    label: object.label.to_owned(),
                    yaw: object.yaw,
                    points: pts,
                });
            }
        }
        spoil(rng, config, &mut protos);
        views.push(protos);
    }

    // The source (view a) is moved by a random 4-DoF motion M; T_ref_src = M⁻¹.
    let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let motion = Transform64::from_parts(
        Translation3::new(
            rng.random_range(-10.0..10.0),
            rng.random_range(-10.0..10.0),
            rng.random_range(-1.0..1.0),
        ),
        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw),
    );
    let motion32: nalgebra::IsometryMatrix3<f32> = nalgebra::convert(motion);
    let reference_protos = views.pop().unwrap_or_default();
    let src_protos = views.pop().unwrap_or_default();
    let (src, src_ids) = build_scene(rng, src_protos, Some(&motion32), yaw as f32);
    let (reference, ref_ids) = build_scene(rng, reference_protos, None, 0.0);
    let mut matches: Vec<(u16, u16)> =
        src_ids.iter().filter_map(|(object, &a)| ref_ids.get(object).map(|&b| (a, b))).collect();
    matches.sort_unstable();
    SynthPair { src, reference, t_ref_src: motion.inverse(), matches, overlap }
}

fn count_per_object(points: &[(usize, Point3<f32>)], objects: usize) -> Vec<usize> {
    let mut counts = vec![0; objects];
    for (o, _) in points {
        counts[*o] += 1;
    }
    counts
}

/// Over/under-segmentation, label confusion and spurious clutter, in place.
fn spoil(rng: &mut ChaCha8Rng, config: &SynthConfig, protos: &mut Vec<Proto>) {
    // Under-segmentation: merge close objects of one class (chairs at a table, say).
    let mut i = 0;
    while i < protos.len() {
        let close = (i + 1..protos.len()).find(|&j| {
            protos[i].label == protos[j].label
                && protos[i].label != "wall"
                && (centroid(&protos[i].points) - centroid(&protos[j].points)).norm() < 0.9
        });
        if let Some(j) = close.filter(|_| rng.random_bool(config.undersegment)) {
            let merged = protos.remove(j);
            protos[i].points.extend(merged.points);
        }
        i += 1;
    }
    // Over-segmentation: split a long object across its length.
    let mut halves = Vec::new();
    for p in protos.iter_mut() {
        let extent = node_from_points(0, "", p.yaw, &p.points).extent;
        if extent.x > 1.2 && p.label != "floor" && rng.random_bool(config.oversegment) {
            let axis = Vector3::new(p.yaw.cos(), p.yaw.sin(), 0.0);
            let mid = centroid(&p.points).coords.dot(&axis);
            let (a, b): (Vec<_>, Vec<_>) = p.points.iter().partition(|q| q.coords.dot(&axis) < mid);
            if a.len() >= MIN_VIEW_POINTS / 2 && b.len() >= MIN_VIEW_POINTS / 2 {
                let (big, small) = if a.len() >= b.len() { (a, b) } else { (b, a) };
                p.points = big;
                halves.push(Proto {
                    object: None,
                    label: p.label.clone(),
                    yaw: p.yaw,
                    points: small,
                });
            }
        }
    }
    protos.extend(halves);
    // Label confusion among near-synonyms.
    for p in protos.iter_mut() {
        if rng.random_bool(config.label_confusion)
            && let Some(group) = SYNONYMS.iter().find(|g| g.contains(&p.label.as_str()))
        {
            p.label = group[rng.random_range(0..group.len())].to_owned();
        }
    }
    // Spurious clutter: small boxes no other view sees.
    let Some(floor) = protos.iter().find(|p| p.label == "floor").map(|p| centroid(&p.points))
    else {
        return;
    };
    for _ in 0..rng.random_range(0..=config.max_spurious) {
        let c = floor
            + Vector3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(0.1..1.2),
            );
        let size = Vector3::new(
            rng.random_range(0.1..0.5),
            rng.random_range(0.1..0.5),
            rng.random_range(0.1..0.5),
        );
        let points = (0..MIN_VIEW_POINTS + rng.random_range(0..80))
            .map(|_| {
                c + size.component_mul(&Vector3::new(
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                ))
            })
            .collect();
        let label = CLUTTER[rng.random_range(0..CLUTTER.len())].to_owned();
        protos.push(Proto { object: None, label, yaw: 0.0, points });
    }
}

fn centroid(points: &[Point3<f32>]) -> Point3<f32> {
    let n = points.len().max(1) as f32;
    Point3::from(points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n)
}

/// Builds a view's scene, renumbering ids at random and moving it by `motion` when given.
/// Returns the scene and, per room object it shows, its node id.
fn build_scene(
    rng: &mut ChaCha8Rng,
    protos: Vec<Proto>,
    motion: Option<&nalgebra::IsometryMatrix3<f32>>,
    yaw_offset: f32,
) -> (Scene, HashMap<usize, u16>) {
    let mut ids: Vec<u16> = (1..=protos.len() as u16 * 3).collect();
    ids.shuffle(rng);
    let mut scene = Scene::default();
    let mut by_object = HashMap::new();
    for (proto, id) in protos.into_iter().zip(ids) {
        let points: Vec<Point3<f32>> = match motion {
            Some(m) => proto.points.iter().map(|p| m * p).collect(),
            None => proto.points,
        };
        scene.nodes.push(node_from_points(id, &proto.label, proto.yaw + yaw_offset, &points));
        scene.instances.extend(std::iter::repeat_n(id, points.len()));
        scene.points.extend(points);
        if let Some(o) = proto.object {
            by_object.insert(o, id);
        }
    }
    (scene, by_object)
}
