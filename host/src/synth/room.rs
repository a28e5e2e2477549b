//! Furnished rooms laid out by plausible rules: chairs around tables, monitors on desks, beds
//! with nightstands, shelves and cabinets against walls, doors and windows in the walls.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Every label a room can hold.
pub const LABELS: [&str; 33] = [
    "floor",
    "wall",
    "door",
    "window",
    "desk",
    "monitor",
    "office chair",
    "chair",
    "cabinet",
    "bookshelf",
    "bed",
    "nightstand",
    "lamp",
    "pillow",
    "wardrobe",
    "sofa",
    "tv stand",
    "tv",
    "coffee table",
    "armchair",
    "table",
    "plant",
    "trash can",
    "picture",
    "otherprop",
    "box",
    "bag",
    "bottle",
    "otherfurniture",
    "clothes",
    "shelf",
    "couch",
    "light",
];

/// One object of a room, in the room frame (metres, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Label (ScanNet / NYU40 style names).
    pub label: &'static str,
    /// Box center.
    pub center: [f32; 3],
    /// Box size along its own axes: length, width, height.
    pub size: [f32; 3],
    /// Yaw of the box's length axis.
    pub yaw: f32,
    /// Which surfaces get points.
    pub surface: Surface,
}

/// Where the mapping system sees points of an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// Every face but the bottom.
    Solid,
    /// Only the top face (floors).
    Top,
    /// Only the face towards the room (walls, doors, windows, pictures).
    Front,
}

/// The kinds of room generated, each with its furniture rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoomKind {
    /// Desks with chairs and monitors, cabinets, shelves.
    Office,
    /// A bed with nightstands and lamps, a wardrobe, a desk.
    Bedroom,
    /// A sofa facing a TV, a coffee table, armchairs, shelves.
    Living,
    /// A table with chairs around it, cabinets.
    Dining,
}

/// A generated room.
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    /// Floor size x, y, metres.
    pub size: [f32; 2],
    /// The room kind.
    pub kind: RoomKind,
    /// Every object, floor and walls first.
    pub objects: Vec<Object>,
}

struct Layout {
    size: [f32; 2],
    footprints: Vec<[f32; 4]>, // x0, y0, x1, y1
    objects: Vec<Object>,
}

impl Layout {
    /// Places a floor-standing box if its footprint is free and inside the room.
    fn place(
        &mut self,
        label: &'static str,
        c: [f32; 2],
        size: [f32; 3],
        yaw: f32,
        z0: f32,
    ) -> bool {
        let (s, co) = (yaw.sin().abs(), yaw.cos().abs());
        let hx = 0.5 * (size[0] * co + size[1] * s);
        let hy = 0.5 * (size[0] * s + size[1] * co);
        let fp = [c[0] - hx, c[1] - hy, c[0] + hx, c[1] + hy];
        let inside = fp[0] > 0.05
            && fp[1] > 0.05
            && fp[2] < self.size[0] - 0.05
            && fp[3] < self.size[1] - 0.05;
        let free = self
            .footprints
            .iter()
            .all(|o| fp[2] <= o[0] || fp[0] >= o[2] || fp[3] <= o[1] || fp[1] >= o[3]);
        if !(inside && (free || z0 > 0.0)) {
            return false;
        }
        if z0 == 0.0 {
            self.footprints.push(fp);
        }
        let center = [c[0], c[1], z0 + 0.5 * size[2]];
        self.objects.push(Object { label, center, size, yaw, surface: Surface::Solid });
        true
    }

    /// A point `depth/2` off a random wall and the yaw that faces into the room.
    fn against_wall(&self, rng: &mut ChaCha8Rng, depth: f32, length: f32) -> ([f32; 2], f32) {
        let [lx, ly] = self.size;
        let margin = 0.5 * length + 0.1;
        let along = |rng: &mut ChaCha8Rng, span: f32| {
            rng.random_range(margin..(span - margin).max(margin + 0.01))
        };
        match rng.random_range(0..4) {
            0 => ([along(rng, lx), 0.5 * depth + 0.06], 0.0),
            1 => ([along(rng, lx), ly - 0.5 * depth - 0.06], 0.0),
            2 => ([0.5 * depth + 0.06, along(rng, ly)], std::f32::consts::FRAC_PI_2),
            _ => ([lx - 0.5 * depth - 0.06, along(rng, ly)], std::f32::consts::FRAC_PI_2),
        }
    }

    fn place_against_wall(
        &mut self,
        label: &'static str,
        size: [f32; 3],
        rng: &mut ChaCha8Rng,
    ) -> Option<[f32; 2]> {
        for _ in 0..30 {
            let (c, yaw) = self.against_wall(rng, size[1], size[0]);
            if self.place(label, c, size, yaw, 0.0) {
                return Some(c);
            }
        }
        None
    }

    fn place_free(
        &mut self,
        label: &'static str,
        size: [f32; 3],
        rng: &mut ChaCha8Rng,
    ) -> Option<([f32; 2], f32)> {
        for _ in 0..30 {
            let c = [
                rng.random_range(0.5..self.size[0] - 0.5),
                rng.random_range(0.5..self.size[1] - 0.5),
            ];
            let yaw = rng.random_range(0..4) as f32 * std::f32::consts::FRAC_PI_2
                + rng.random_range(-0.15..0.15);
            if self.place(label, c, size, yaw, 0.0) {
                return Some((c, yaw));
            }
        }
        None
    }

    /// Chairs around a table at `c` of size `size` (yaw `yaw`), facing it.
    fn chairs_around(
        &mut self,
        rng: &mut ChaCha8Rng,
        c: [f32; 2],
        size: [f32; 3],
        yaw: f32,
        count: usize,
    ) {
        let (s, co) = (yaw.sin(), yaw.cos());
        let sides = [
            (0.5 * size[0] + 0.35, 0.0),
            (-0.5 * size[0] - 0.35, 0.0),
            (0.0, 0.5 * size[1] + 0.35),
            (0.0, -0.5 * size[1] - 0.35),
        ];
        let mut placed = 0;
        for (i, (dx, dy)) in sides.iter().cycle().take(8).enumerate() {
            if placed == count {
                break;
            }
            let shift = if i >= 4 { 0.3 } else { -0.0 };
            let (dx, dy) = if dx.abs() > 0.0 { (*dx, dy + shift) } else { (dx + shift, *dy) };
            let p = [c[0] + co * dx - s * dy, c[1] + s * dx + co * dy];
            let chair = chair_size(rng);
            if self.place("chair", p, chair, yaw + rng.random_range(-0.3..0.3), 0.0) {
                placed += 1;
            }
        }
    }

    /// A thin object on the surface of the last placed object (monitor on a desk, lamp on a
    /// nightstand).
    fn on_top(&mut self, label: &'static str, size: [f32; 3], rng: &mut ChaCha8Rng) {
        let Some(base) = self.objects.last().cloned() else { return };
        let jitter = [
            rng.random_range(-0.15..0.15) * base.size[0],
            rng.random_range(-0.1..0.1) * base.size[1],
        ];
        let (s, co) = (base.yaw.sin(), base.yaw.cos());
        let c = [
            base.center[0] + co * jitter[0] - s * jitter[1],
            base.center[1] + s * jitter[0] + co * jitter[1],
        ];
        let top = base.center[2] + 0.5 * base.size[2];
        self.place(label, c, size, base.yaw, top);
    }
}

fn chair_size(rng: &mut ChaCha8Rng) -> [f32; 3] {
    [rng.random_range(0.45..0.65), rng.random_range(0.45..0.6), rng.random_range(0.8..1.05)]
}

fn jittered(rng: &mut ChaCha8Rng, base: [f32; 3], spread: f32) -> [f32; 3] {
    base.map(|v| v * rng.random_range(1.0 - spread..1.0 + spread))
}

/// Generates one furnished room.
pub fn generate(rng: &mut ChaCha8Rng) -> Room {
    let kind = [RoomKind::Office, RoomKind::Bedroom, RoomKind::Living, RoomKind::Dining]
        [rng.random_range(0..4)];
    let size = [rng.random_range(4.5f32..9.0), rng.random_range(3.5f32..7.0)];
    let height = rng.random_range(2.5f32..3.0);
    let mut layout = Layout { size, footprints: Vec::new(), objects: Vec::new() };
    let [lx, ly] = size;
    let floor = Object {
        label: "floor",
        center: [0.5 * lx, 0.5 * ly, 0.0],
        size: [lx, ly, 0.05],
        yaw: 0.0,
        surface: Surface::Top,
    };
    layout.objects.push(floor);
    let walls = [
        ([0.5 * lx, 0.0], lx, 0.0),
        ([0.5 * lx, ly], lx, 0.0),
        ([0.0, 0.5 * ly], ly, std::f32::consts::FRAC_PI_2),
        ([lx, 0.5 * ly], ly, std::f32::consts::FRAC_PI_2),
    ];
    for (c, length, yaw) in walls {
        layout.objects.push(Object {
            label: "wall",
            center: [c[0], c[1], 0.5 * height],
            size: [length, 0.1, height],
            yaw,
            surface: Surface::Front,
        });
    }
    // Doors and windows sit in the walls.
    for (label, count, z, size) in [
        ("door", rng.random_range(1..3), 1.0, [0.9, 0.08, 2.0]),
        ("window", rng.random_range(0..3), 1.5, [1.2, 0.08, 1.1]),
    ] {
        for _ in 0..count {
            let (c, yaw) = layout.against_wall(rng, 0.0, size[0]);
            let (length, width, h) = (size[0], size[1], size[2]);
            layout.objects.push(Object {
                label,
                center: [c[0], c[1], z],
                size: [length, width, h],
                yaw,
                surface: Surface::Front,
            });
        }
    }
    match kind {
        RoomKind::Office => {
            for _ in 0..rng.random_range(2..5) {
                let desk = jittered(rng, [1.4, 0.7, 0.75], 0.12);
                if let Some(c) = layout.place_against_wall("desk", desk, rng) {
                    layout.on_top("monitor", jittered(rng, [0.55, 0.2, 0.4], 0.15), rng);
                    let yaw = layout
                        .objects
                        .iter()
                        .rev()
                        .find(|o| o.label == "desk")
                        .map_or(0.0, |o| o.yaw);
                    let toward = [(0.5 * lx - c[0]).signum(), (0.5 * ly - c[1]).signum()];
                    let offset =
                        if yaw == 0.0 { [0.0, 0.7 * toward[1]] } else { [0.7 * toward[0], 0.0] };
                    let chair = chair_size(rng);
                    layout.place(
                        "office chair",
                        [c[0] + offset[0], c[1] + offset[1]],
                        chair,
                        yaw,
                        0.0,
                    );
                }
            }
            for label in ["cabinet", "bookshelf", "cabinet"] {
                layout.place_against_wall(label, jittered(rng, [0.9, 0.45, 1.3], 0.25), rng);
            }
        }
        RoomKind::Bedroom => {
            let bed = jittered(rng, [2.0, 1.5, 0.55], 0.1);
            if let Some(c) = layout.place_against_wall("bed", bed, rng) {
                let yaw = layout.objects.last().map_or(0.0, |o| o.yaw);
                let (s, co) = (yaw.sin(), yaw.cos());
                for side in [-1.0, 1.0] {
                    let d = 0.5 * bed[0] + 0.3;
                    let p = [c[0] + co * d * side, c[1] + s * d * side];
                    let stand = jittered(rng, [0.45, 0.4, 0.55], 0.1);
                    if layout.place("nightstand", p, stand, yaw, 0.0) {
                        layout.on_top("lamp", jittered(rng, [0.25, 0.25, 0.45], 0.2), rng);
                    }
                }
                layout.place_free("pillow", [0.5, 0.35, 0.15], rng);
            }
            layout.place_against_wall("wardrobe", jittered(rng, [1.2, 0.6, 2.0], 0.1), rng);
            if layout
                .place_against_wall("desk", jittered(rng, [1.1, 0.6, 0.75], 0.1), rng)
                .is_some()
            {
                layout.place_free("chair", chair_size(rng), rng);
            }
        }
        RoomKind::Living => {
            layout.place_against_wall("sofa", jittered(rng, [2.0, 0.9, 0.85], 0.12), rng);
            if layout
                .place_against_wall("tv stand", jittered(rng, [1.5, 0.45, 0.5], 0.1), rng)
                .is_some()
            {
                layout.on_top("tv", jittered(rng, [1.1, 0.1, 0.65], 0.15), rng);
            }
            layout.place_free("coffee table", jittered(rng, [1.0, 0.6, 0.45], 0.15), rng);
            for _ in 0..rng.random_range(1..3) {
                layout.place_free("armchair", jittered(rng, [0.8, 0.8, 0.9], 0.1), rng);
            }
            layout.place_against_wall("bookshelf", jittered(rng, [1.0, 0.35, 1.8], 0.15), rng);
        }
        RoomKind::Dining => {
            let table = jittered(rng, [1.6, 0.9, 0.75], 0.15);
            if let Some((c, yaw)) = layout.place_free("table", table, rng) {
                let count = rng.random_range(3..7);
                layout.chairs_around(rng, c, table, yaw, count);
            }
            layout.place_against_wall("cabinet", jittered(rng, [1.2, 0.45, 0.9], 0.2), rng);
        }
    }
    for (label, size) in
        [("plant", [0.4, 0.4, 0.9]), ("trash can", [0.3, 0.3, 0.4]), ("lamp", [0.35, 0.35, 1.5])]
    {
        if rng.random_bool(0.6) {
            layout.place_free(label, jittered(rng, size, 0.2), rng);
        }
    }
    // Small things on furniture and on the floor: real maps are full of them (`otherprop` is
    // the most frequent ScanNet label).
    const SMALL: [&str; 8] = [
        "otherprop",
        "otherprop",
        "otherprop",
        "box",
        "bag",
        "bottle",
        "otherfurniture",
        "clothes",
    ];
    let furniture: Vec<usize> = (0..layout.objects.len())
        .filter(|&i| layout.objects[i].surface == Surface::Solid && layout.objects[i].size[2] < 1.2)
        .collect();
    for _ in 0..rng.random_range(6..16) {
        let label = SMALL[rng.random_range(0..SMALL.len())];
        let size =
            [rng.random_range(0.15..0.6), rng.random_range(0.15..0.45), rng.random_range(0.1..0.5)];
        if !furniture.is_empty() && rng.random_bool(0.5) {
            let base = layout.objects[furniture[rng.random_range(0..furniture.len())]].clone();
            let (s, co) = (base.yaw.sin(), base.yaw.cos());
            let (dx, dy) = (
                rng.random_range(-0.4..0.4) * base.size[0],
                rng.random_range(-0.4..0.4) * base.size[1],
            );
            let c = [base.center[0] + co * dx - s * dy, base.center[1] + s * dx + co * dy];
            layout.place(label, c, size, base.yaw, base.center[2] + 0.5 * base.size[2]);
        } else {
            layout.place_free(label, size, rng);
        }
    }
    if rng.random_bool(0.7) {
        let (c, yaw) = layout.against_wall(rng, 0.0, 0.8);
        layout.objects.push(Object {
            label: "picture",
            center: [c[0], c[1], 1.6],
            size: [0.8, 0.04, 0.6],
            yaw,
            surface: Surface::Front,
        });
    }
    Room { size, kind, objects: layout.objects }
}
