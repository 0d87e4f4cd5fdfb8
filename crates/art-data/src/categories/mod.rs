//! The procedural categories. Each is a set of rules over shape, proportions,
//! materials and articulation that builds one object in its rest state (all
//! closed); [`build_object`] then normalises it into the bounding sphere,
//! applies the articulation conventions and the part order rule.

mod appliances;
mod fixtures;
mod furniture;
mod household;
mod small;
mod static_parts;

use crate::materials::{random_material, Surface};
use crate::shapes::PartBuilder;
use art_core::conventions::{canonicalise_joints, normalise_into_sphere, sort_parts};
use art_core::{Aabb, ArticulatedObject, Joint, JointKind, Part, TriMesh, UnitVec3, Vec3};
use rand::Rng;

/// The generator's categories (`art generate --category NAME`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Category {
    Laptop,
    Dishwasher,
    Fridge,
    DrawerCabinet,
    Bucket,
    Microwave,
    Storage,
    Oven,
    WashingMachine,
    TrashCan,
    Toilet,
    Door,
    SlidingWindow,
    CasementWindow,
    Faucet,
    ControlBox,
    /// Static multi-part objects for pre-training (no joints).
    Static,
}

impl Category {
    /// The first seven articulated categories, those the bundled weights
    /// before session 34 were trained on (the overfit benchmark's seven
    /// objects and the training-step benchmark keep to them).
    pub const ORIGINAL: [Category; 7] = [
        Category::Laptop,
        Category::Dishwasher,
        Category::Fridge,
        Category::DrawerCabinet,
        Category::Bucket,
        Category::Microwave,
        Category::Storage,
    ];

    /// Every articulated category (`--category all`): the original seven,
    /// then the household objects added after them, then the fixtures and
    /// controls.
    pub const ARTICULATED: [Category; 16] = [
        Category::Laptop,
        Category::Dishwasher,
        Category::Fridge,
        Category::DrawerCabinet,
        Category::Bucket,
        Category::Microwave,
        Category::Storage,
        Category::Oven,
        Category::WashingMachine,
        Category::TrashCan,
        Category::Toilet,
        Category::Door,
        Category::SlidingWindow,
        Category::CasementWindow,
        Category::Faucet,
        Category::ControlBox,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Category::Laptop => "laptop",
            Category::Dishwasher => "dishwasher",
            Category::Fridge => "fridge",
            Category::DrawerCabinet => "drawer-cabinet",
            Category::Bucket => "bucket",
            Category::Microwave => "microwave",
            Category::Storage => "storage",
            Category::Oven => "oven",
            Category::WashingMachine => "washing-machine",
            Category::TrashCan => "trash-can",
            Category::Toilet => "toilet",
            Category::Door => "door",
            Category::SlidingWindow => "sliding-window",
            Category::CasementWindow => "casement-window",
            Category::Faucet => "faucet",
            Category::ControlBox => "control-box",
            Category::Static => "static",
        }
    }

    pub fn from_name(name: &str) -> Option<Category> {
        Category::ARTICULATED.into_iter().chain([Category::Static]).find(|c| c.name() == name)
    }
}

/// A generated object before any trajectory: the rest state, normalised and
/// ordered, with empty `values`, plus the category's motion constraints.
#[derive(Debug, Clone)]
pub struct ObjectSpec {
    pub object: ArticulatedObject,
    /// `(part, gate, fraction)`: part `part` may only be away from rest in a
    /// state where part `gate` is opened to at least `fraction` of its range
    /// (a dishwasher's racks need the door open). Indices in part order.
    pub requires: Vec<(usize, usize, f64)>,
}

/// A part as the category rules make it: a name, its mesh and its joint
/// (limits `[0, max]`, opening positive).
#[derive(Debug)]
pub(crate) struct RawPart {
    pub name: String,
    pub mesh: TriMesh,
    pub joint: Option<Joint>,
}

/// What a category's rules return.
#[derive(Debug, Default)]
pub(crate) struct RawObject {
    pub parts: Vec<RawPart>,
    /// `(part name, gate part name, fraction)`, see [`ObjectSpec::requires`].
    pub requires: Vec<(String, String, f64)>,
}

impl RawObject {
    /// A static part `base_name` and one jointed part `name` (most
    /// categories), with no motion rules.
    pub(crate) fn pair(
        base_name: &str,
        base: TriMesh,
        name: &str,
        mesh: TriMesh,
        joint: Joint,
    ) -> Self {
        RawObject {
            parts: vec![
                RawPart { name: base_name.into(), mesh: base, joint: None },
                RawPart { name: name.into(), mesh, joint: Some(joint) },
            ],
            requires: vec![],
        }
    }
}

/// Builds one object of `category` from the random stream.
pub fn build_object(category: Category, rng: &mut impl Rng, radius: f64) -> ObjectSpec {
    let raw = match category {
        Category::Laptop => small::laptop(rng),
        Category::Bucket => small::bucket(rng),
        Category::Dishwasher => appliances::dishwasher(rng),
        Category::Fridge => appliances::fridge(rng),
        Category::Microwave => appliances::microwave(rng),
        Category::DrawerCabinet => furniture::drawer_cabinet(rng),
        Category::Storage => furniture::storage(rng),
        Category::Oven => household::oven(rng),
        Category::WashingMachine => household::washing_machine(rng),
        Category::TrashCan => household::trash_can(rng),
        Category::Toilet => household::toilet(rng),
        Category::Door => household::door_in_frame(rng),
        Category::SlidingWindow => household::sliding_window(rng),
        Category::CasementWindow => fixtures::casement_window(rng),
        Category::Faucet => fixtures::faucet(rng),
        Category::ControlBox => fixtures::control_box(rng),
        Category::Static => static_parts::assembly(rng),
    };
    let parts = raw
        .parts
        .into_iter()
        .map(|p| {
            let bbox =
                p.mesh.aabb().unwrap_or(Aabb { center: Vec3::zeros(), size: Vec3::repeat(1e-3) });
            let mut joint = p.joint;
            if let Some(j) = joint.as_mut() {
                if j.kind == JointKind::Prismatic {
                    j.pivot = bbox.center;
                }
            }
            Part { name: p.name, bbox, joint, values: vec![], mesh: Some(p.mesh) }
        })
        .collect();
    let mut object = ArticulatedObject {
        radius,
        category: Some(category.name().to_string()),
        parts,
        capture_from_object: None,
    };
    normalise_into_sphere(&mut object, radius);
    canonicalise_joints(&mut object);
    sort_parts(&mut object);
    let index_of = |name: &str| object.parts.iter().position(|p| p.name == name);
    let requires = raw
        .requires
        .iter()
        .filter_map(|(a, b, f)| Some((index_of(a)?, index_of(b)?, *f)))
        .collect();
    ObjectSpec { object, requires }
}

// ---- helpers shared by the categories ----

/// A revolute joint about the line through `pivot` along `axis_dir`, its
/// sign chosen so that a positive angle moves `panel_centre` towards `out`.
pub(crate) fn hinge(
    panel_centre: Vec3,
    pivot: Vec3,
    axis_dir: Vec3,
    out: Vec3,
    max_angle: f64,
) -> Joint {
    let mut axis = axis_dir.normalize();
    if axis.cross(&(panel_centre - pivot)).dot(&out) < 0.0 {
        axis = -axis;
    }
    Joint {
        kind: JointKind::Revolute,
        axis: UnitVec3::new_normalize(axis),
        pivot,
        limits: [0.0, max_angle],
    }
}

/// A prismatic joint along `dir` with range `[0, max]` (pivot set later).
pub(crate) fn slide(dir: Vec3, max: f64) -> Joint {
    Joint {
        kind: JointKind::Prismatic,
        axis: UnitVec3::new_normalize(dir),
        pivot: Vec3::zeros(),
        limits: [0.0, max],
    }
}

/// Adds part `rack_{k}` (`mesh`), sliding out along −Y by up to `travel`,
/// and its rule that it moves only once part `gate` is open to 90 % (a
/// dishwasher's and an oven's racks behind their doors).
pub(crate) fn add_gated_rack(
    raw: &mut RawObject,
    k: usize,
    mesh: TriMesh,
    travel: f64,
    gate: &str,
) {
    let name = format!("rack_{k}");
    raw.parts.push(RawPart { name: name.clone(), mesh, joint: Some(slide(-Vec3::y(), travel)) });
    raw.requires.push((name, gate.to_string(), 0.9));
}

pub(crate) fn builder(rng: &mut impl Rng, surface: Surface, tile: f64) -> PartBuilder {
    PartBuilder::new(random_material(rng, surface), tile)
}

/// A dark, slightly bluish colour for screens and glass.
pub(crate) fn glass_color(rng: &mut impl Rng) -> [f32; 3] {
    let g = rng.random_range(0.08..0.25f32);
    [g, g * 1.1, g * 1.3]
}

pub(crate) fn pick<T: Copy>(rng: &mut impl Rng, items: &[T]) -> T {
    items[rng.random_range(0..items.len())]
}

pub(crate) fn aabb(min: [f64; 3], max: [f64; 3]) -> Aabb {
    Aabb::from_min_max(Vec3::from(min), Vec3::from(max))
}
