//! The object catalogue (PAPER.md Table A2 and the localization study):
//! sizes, masses, collision shapes, appearance for the renderer, class ids
//! and detector labels. Pure data: nothing here touches a world.
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// The kinds of object that ride the belt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// Soda can: cylinder 0.045 x 0.107 m, 0.30 kg.
    Can,
    /// Carton (cuboid): 0.055 x 0.04 x 0.10 m, 0.45 kg; length and width randomizable.
    Carton,
    /// Apple: 0.046 x 0.046 x 0.075 m, 0.20 kg.
    Apple,
    /// Triangular prism: 0.05 x 0.05 x 0.12 m, 0.60 kg.
    Prism,
    /// Generic cylinder of the localization study: radius 0.02-0.03 m, height 0.08-0.12 m.
    Cylinder,
}

impl ObjectKind {
    pub const ALL: [ObjectKind; 5] = [ObjectKind::Can, ObjectKind::Carton, ObjectKind::Apple, ObjectKind::Prism, ObjectKind::Cylinder];

    /// The class id in the observation (PAPER.md: one float "object class id").
    pub fn class_id(self) -> u8 {
        match self {
            ObjectKind::Can => 0,
            ObjectKind::Carton => 1,
            ObjectKind::Apple => 2,
            ObjectKind::Prism => 3,
            ObjectKind::Cylinder => 4,
        }
    }

    /// Round in plan (its yaw cannot be seen, and the gripper's yaw need not
    /// follow it): can, cylinder, apple.
    pub fn is_round(self) -> bool {
        matches!(self, ObjectKind::Can | ObjectKind::Cylinder | ObjectKind::Apple)
    }

    /// The detector label. The branded soda can is seen from the overhead
    /// camera by its top, so it is `soda_can_top`; the plain cylinders of the
    /// localization study are `cylinder`. This mapping is the one the dataset
    /// and the detector use.
    pub fn label(self) -> &'static str {
        match self {
            ObjectKind::Can => "soda_can_top",
            ObjectKind::Carton => "cuboid",
            ObjectKind::Apple => "apple",
            ObjectKind::Prism => "triangular_prism",
            ObjectKind::Cylinder => "cylinder",
        }
    }

    /// Name as written in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ObjectKind::Can => "can",
            ObjectKind::Carton => "carton",
            ObjectKind::Apple => "apple",
            ObjectKind::Prism => "prism",
            ObjectKind::Cylinder => "cylinder",
        }
    }

    /// Parses a config / CLI name.
    pub fn from_name(name: &str) -> Option<ObjectKind> {
        ObjectKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl std::fmt::Display for ObjectKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The five detector labels in YOLO class order (alphabetical, as PAPER.md Table 3).
pub const DETECTOR_LABELS: [&str; 5] = ["apple", "cuboid", "cylinder", "soda_can_top", "triangular_prism"];

/// YOLO class index of a kind's label.
pub fn detector_class(kind: ObjectKind) -> usize {
    DETECTOR_LABELS.iter().position(|l| *l == kind.label()).expect("every label is listed")
}

/// Collision geometry in the object's body frame (origin at the centre of
/// mass, z up when the object stands on the belt).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ObjectShape {
    /// Implicit cylinder along z.
    Cylinder { radius_m: f64, height_m: f64 },
    /// Box with full sizes x (length), y (width), z (height).
    Box { size_m: [f64; 3] },
    /// Convex hull of points (apple, prism), origin at the hull's centroid.
    Hull { points_m: Vec<[f64; 3]> },
}

/// Procedural surface of an object, for the renderer and the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Texture {
    Plain,
    /// A band around a can with a lid of another colour.
    CanLabel {
        band_rgba: [f32; 4],
        lid_rgba: [f32; 4],
    },
    /// Printed panels on a carton.
    CartonPrint {
        panel_rgba: [f32; 4],
    },
    /// Speckled apple skin.
    AppleSkin {
        speckle_rgba: [f32; 4],
    },
}

/// What the renderer needs to draw an object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Appearance {
    pub base_rgba: [f32; 4],
    pub texture: Texture,
}

/// One concrete object: kind, geometry, mass, appearance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectSpec {
    pub kind: ObjectKind,
    pub shape: ObjectShape,
    pub mass_kg: f64,
    pub appearance: Appearance,
    /// Lateral friction of the object's surface (Bullet multiplies it with the other side's).
    pub friction: f64,
}

/// Soda can (Table A2): 0.045 x 0.045 x 0.107 m, 0.30 kg.
pub const CAN_RADIUS_M: f64 = 0.0225;
pub const CAN_HEIGHT_M: f64 = 0.107;
pub const CAN_MASS_KG: f64 = 0.30;
/// Carton (Table A2): 0.055 x 0.04 x 0.10 m, 0.45 kg.
pub const CARTON_SIZE_M: [f64; 3] = [0.055, 0.04, 0.10];
pub const CARTON_MASS_KG: f64 = 0.45;
/// Apple (Table A2): 0.046 x 0.046 x 0.075 m, 0.20 kg.
pub const APPLE_SIZE_M: [f64; 3] = [0.046, 0.046, 0.075];
pub const APPLE_MASS_KG: f64 = 0.20;
/// Triangular prism (Table A2): 0.05 x 0.05 x 0.12 m, 0.60 kg: an isosceles
/// triangle of base 0.05 and height 0.05, standing 0.12 tall.
pub const PRISM_SIZE_M: [f64; 3] = [0.05, 0.05, 0.12];
pub const PRISM_MASS_KG: f64 = 0.60;
/// Density of the generic cylinders: the soda can's (0.30 kg over its volume).
pub fn can_density_kgpm3() -> f64 {
    CAN_MASS_KG / (std::f64::consts::PI * CAN_RADIUS_M * CAN_RADIUS_M * CAN_HEIGHT_M)
}

impl ObjectShape {
    /// Height of the shape standing on the belt (m).
    pub fn height_m(&self) -> f64 {
        match self {
            ObjectShape::Cylinder { height_m, .. } => *height_m,
            ObjectShape::Box { size_m } => size_m[2],
            ObjectShape::Hull { points_m } => {
                let (lo, hi) = points_m.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[2]), hi.max(p[2])));
                hi - lo
            }
        }
    }

    /// Distance from the centre of mass down to the lowest point (m).
    pub fn bottom_offset_m(&self) -> f64 {
        match self {
            ObjectShape::Cylinder { height_m, .. } => height_m / 2.0,
            ObjectShape::Box { size_m } => size_m[2] / 2.0,
            ObjectShape::Hull { points_m } => -points_m.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min),
        }
    }

    /// Hull points as nalgebra points.
    pub fn hull_points(&self) -> Option<Vec<Point3<f64>>> {
        match self {
            ObjectShape::Hull { points_m } => Some(points_m.iter().map(|p| Point3::new(p[0], p[1], p[2])).collect()),
            _ => None,
        }
    }
}

/// Apple hull: a spheroid flattened at the bottom so it stands on the belt
/// (real apples rest on a flat-ish base), 12 x 8 points, exactly the Table A2
/// size: 0.046 wide, 0.075 from the flat base to the top.
pub fn apple_hull(size_m: [f64; 3]) -> Vec<[f64; 3]> {
    const FLAT: f64 = 0.85;
    let (rx, ry, rz) = (size_m[0] / 2.0, size_m[1] / 2.0, size_m[2] / (1.0 + FLAT));
    let flat_z = -FLAT * rz;
    let mut pts = Vec::new();
    for ring in 0..=8 {
        let theta = std::f64::consts::PI * ring as f64 / 8.0;
        let z = -rz * theta.cos();
        let r = theta.sin();
        for seg in 0..12 {
            let phi = std::f64::consts::TAU * seg as f64 / 12.0;
            let p = [rx * r * phi.cos(), ry * r * phi.sin(), z.max(flat_z)];
            if ring == 0 || ring == 8 {
                pts.push([0.0, 0.0, z.max(flat_z)]);
                break;
            }
            pts.push(p);
        }
    }
    recentre_on_centroid(pts)
}

/// Prism hull: isosceles triangle of base `size[0]` (along x) and height
/// `size[1]` (along y), extruded `size[2]` along z, origin at the centroid.
pub fn prism_hull(size_m: [f64; 3]) -> Vec<[f64; 3]> {
    let (b, h, l) = (size_m[0], size_m[1], size_m[2]);
    let tri = [[-b / 2.0, 0.0], [b / 2.0, 0.0], [0.0, h]];
    let mut pts = Vec::new();
    for z in [-l / 2.0, l / 2.0] {
        for p in tri {
            pts.push([p[0], p[1], z]);
        }
    }
    recentre_on_centroid(pts)
}

/// Shifts points so the centroid of their convex solid is at the origin
/// (exact for the prism's triangle; a close estimate for the apple).
fn recentre_on_centroid(pts: Vec<[f64; 3]>) -> Vec<[f64; 3]> {
    // For a prism the solid's centroid is the triangle's centroid; for the
    // apple the vertex mean of the rings is a good estimate.
    let n = pts.len() as f64;
    let mut c = pts.iter().fold(Vector3::zeros(), |acc, p| acc + Vector3::new(p[0], p[1], p[2])) / n;
    if pts.len() == 6 {
        // Triangle centroid = mean of its three vertices; z centre = 0.
        c = Vector3::new((pts[0][0] + pts[1][0] + pts[2][0]) / 3.0, (pts[0][1] + pts[1][1] + pts[2][1]) / 3.0, 0.0);
    }
    pts.into_iter().map(|p| [p[0] - c.x, p[1] - c.y, p[2] - c.z]).collect()
}

impl ObjectSpec {
    /// The nominal object of a kind (Table A2 sizes; cylinder: r 0.025, h 0.10).
    pub fn nominal(kind: ObjectKind) -> ObjectSpec {
        match kind {
            ObjectKind::Can => ObjectSpec {
                kind,
                shape: ObjectShape::Cylinder { radius_m: CAN_RADIUS_M, height_m: CAN_HEIGHT_M },
                mass_kg: CAN_MASS_KG,
                appearance: Appearance {
                    base_rgba: [0.78, 0.08, 0.10, 1.0],
                    texture: Texture::CanLabel { band_rgba: [0.95, 0.95, 0.95, 1.0], lid_rgba: [0.75, 0.75, 0.78, 1.0] },
                },
                friction: 0.5,
            },
            ObjectKind::Carton => ObjectSpec::carton(CARTON_SIZE_M[0], CARTON_SIZE_M[1]),
            ObjectKind::Apple => ObjectSpec {
                kind,
                shape: ObjectShape::Hull { points_m: apple_hull(APPLE_SIZE_M) },
                mass_kg: APPLE_MASS_KG,
                appearance: Appearance {
                    base_rgba: [0.70, 0.12, 0.08, 1.0],
                    texture: Texture::AppleSkin { speckle_rgba: [0.95, 0.80, 0.30, 1.0] },
                },
                friction: 0.5,
            },
            ObjectKind::Prism => ObjectSpec {
                kind,
                shape: ObjectShape::Hull { points_m: prism_hull(PRISM_SIZE_M) },
                mass_kg: PRISM_MASS_KG,
                appearance: Appearance { base_rgba: [0.15, 0.35, 0.80, 1.0], texture: Texture::Plain },
                friction: 0.5,
            },
            ObjectKind::Cylinder => ObjectSpec::cylinder(0.025, 0.10),
        }
    }

    /// A carton of a given length (x) and width (y), Table A2 height and mass.
    pub fn carton(length_m: f64, width_m: f64) -> ObjectSpec {
        ObjectSpec {
            kind: ObjectKind::Carton,
            shape: ObjectShape::Box { size_m: [length_m, width_m, CARTON_SIZE_M[2]] },
            mass_kg: CARTON_MASS_KG,
            appearance: Appearance {
                base_rgba: [0.92, 0.90, 0.85, 1.0],
                texture: Texture::CartonPrint { panel_rgba: [0.10, 0.45, 0.85, 1.0] },
            },
            friction: 0.5,
        }
    }

    /// A generic cylinder of the localization study, with the can's density.
    pub fn cylinder(radius_m: f64, height_m: f64) -> ObjectSpec {
        ObjectSpec {
            kind: ObjectKind::Cylinder,
            shape: ObjectShape::Cylinder { radius_m, height_m },
            mass_kg: can_density_kgpm3() * std::f64::consts::PI * radius_m * radius_m * height_m,
            appearance: Appearance { base_rgba: [0.60, 0.60, 0.62, 1.0], texture: Texture::Plain },
            friction: 0.5,
        }
    }

    /// Centre of the object's footprint in its body frame (m): where the
    /// fingers should close so both touch at once. The centre of mass for
    /// symmetric shapes; for the prism, halfway between base face and apex.
    pub fn grasp_center_local(&self) -> Vector3<f64> {
        match &self.shape {
            ObjectShape::Hull { points_m } => {
                let (lo, hi) = points_m.iter().fold((Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| {
                    (lo.inf(&Vector3::from(*p)), hi.sup(&Vector3::from(*p)))
                });
                let c = (lo + hi) / 2.0;
                Vector3::new(c.x, c.y, 0.0)
            }
            _ => Vector3::zeros(),
        }
    }

    /// Width across the fingers' closing direction when the gripper's yaw
    /// equals the object's yaw (m): what must fit in the 0.08 m opening.
    pub fn grip_width_m(&self) -> f64 {
        match &self.shape {
            ObjectShape::Cylinder { radius_m, .. } => 2.0 * radius_m,
            ObjectShape::Box { size_m } => size_m[1],
            ObjectShape::Hull { points_m } => {
                let (lo, hi) = points_m.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
                hi - lo
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_has_the_papers_sizes_and_masses() {
        let can = ObjectSpec::nominal(ObjectKind::Can);
        assert_eq!(can.mass_kg, 0.30);
        assert!((can.shape.height_m() - 0.107).abs() < 1e-12);
        assert!((can.grip_width_m() - 0.045).abs() < 1e-12);
        let carton = ObjectSpec::nominal(ObjectKind::Carton);
        assert_eq!(carton.shape, ObjectShape::Box { size_m: [0.055, 0.04, 0.10] });
        assert_eq!(carton.mass_kg, 0.45);
        let apple = ObjectSpec::nominal(ObjectKind::Apple);
        assert!((apple.shape.height_m() - 0.075).abs() < 1e-12);
        assert!((apple.grip_width_m() - 0.046).abs() < 1e-3);
        let prism = ObjectSpec::nominal(ObjectKind::Prism);
        assert!((prism.shape.height_m() - 0.12).abs() < 1e-12);
        assert!((prism.grip_width_m() - 0.05).abs() < 1e-12);
        assert_eq!(prism.mass_kg, 0.60);
        let cyl = ObjectSpec::cylinder(0.0225, 0.107);
        assert!((cyl.mass_kg - 0.30).abs() < 1e-9, "same density as the can");
    }

    #[test]
    fn prism_hull_is_centred_on_its_centroid() {
        let pts = prism_hull(PRISM_SIZE_M);
        let mean_y: f64 = pts[..3].iter().map(|p| p[1]).sum::<f64>() / 3.0;
        assert!(mean_y.abs() < 1e-15);
        assert!((pts[2][1] - 2.0 * 0.05 / 3.0).abs() < 1e-15, "apex at 2h/3 above the centroid");
    }

    #[test]
    fn labels_cover_the_five_detector_classes() {
        let mut labels: Vec<&str> = ObjectKind::ALL.iter().map(|k| k.label()).collect();
        labels.sort();
        assert_eq!(labels, DETECTOR_LABELS.to_vec());
        assert_eq!(detector_class(ObjectKind::Apple), 0);
        assert_eq!(detector_class(ObjectKind::Can), 3);
        for k in ObjectKind::ALL {
            assert_eq!(ObjectKind::from_name(k.name()), Some(k));
        }
    }
}
