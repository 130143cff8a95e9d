//! The conveyor: a kinematic belt surface moved along +y by speed * dt every
//! step, so objects on it are carried by friction (they can slip, tip, or be
//! pushed by the arm) and the contact points stay persistent in the belt's
//! frame. See docs/design/conveyor-cell.md for why this and not Bullet's contact-motion
//! callback.
//!
//! Belt frame: origin at the centre of the belt's top surface, world
//! (0.50, 0, 0.10); axes parallel to the world's: x across the belt (away
//! from the robot), y along the travel direction, z up. The belt is 0.40 m
//! wide, its near edge at world x = 0.30 m (PAPER.md: 300 mm from the base),
//! its visible run 2.0 m long (belt y in [-1, 1]), its top 0.10 m high.
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::config::{Vibration, VibrationMode};
use crate::physics::{BodyHandle, BodyKind, Material, Result, RigidBodyDesc, ShapeDesc, World};

/// Belt width (m).
pub const BELT_WIDTH_M: f64 = 0.40;
/// Visible run along y (m).
pub const BELT_LENGTH_M: f64 = 2.0;
/// Height of the belt's top above the table (m).
pub const BELT_TOP_Z_M: f64 = 0.10;
/// World x of the near edge (m).
pub const BELT_NEAR_EDGE_X_M: f64 = 0.30;
/// Length of the moving surface body (m): longer than the visible run so it
/// can travel `MAX_TRAVEL_M` before it must be moved back.
pub const SURFACE_LENGTH_M: f64 = 6.0;
/// Travel after which the surface jumps back by `REWIND_M` (m).
pub const MAX_TRAVEL_M: f64 = 3.5;
pub const REWIND_M: f64 = 3.0;
/// Friction of the belt's surface (rubber on a can: combined 0.8 x 0.5).
pub const BELT_FRICTION: f64 = 0.8;

/// World pose of the belt frame.
pub fn belt_frame() -> Isometry3<f64> {
    Isometry3::translation(BELT_NEAR_EDGE_X_M + BELT_WIDTH_M / 2.0, 0.0, BELT_TOP_Z_M)
}

/// A point given in the belt frame, in the world.
pub fn belt_to_world(along_m: f64, lateral_m: f64, up_m: f64) -> Point3<f64> {
    belt_frame() * Point3::new(lateral_m, along_m, up_m)
}

/// The moving belt surface of one world.
#[derive(Debug, Clone)]
pub struct Conveyor {
    pub surface: BodyHandle,
    speed_mps: f64,
    /// Distance the surface has moved since the last rewind (m).
    travel_m: f64,
    /// Time since the episode started (s), for vibrations.
    time_s: f64,
    vibration: Option<(Vibration, f64)>,
}

impl Conveyor {
    /// Adds the belt surface (kinematic box) to a world.
    pub fn build(world: &mut World) -> Result<Conveyor> {
        let half = Vector3::new(BELT_WIDTH_M / 2.0, SURFACE_LENGTH_M / 2.0, BELT_TOP_Z_M / 2.0);
        let shape = world.add_shape(&ShapeDesc::Box { half_extents_m: half })?;
        let mut desc = RigidBodyDesc::new(shape, BodyKind::Kinematic, 0.0, Conveyor::surface_pose(0.0, &Vector3::zeros()));
        desc.material = Material { lateral_friction: BELT_FRICTION, ..Material::default() };
        let surface = world.add_body(&desc)?;
        Ok(Conveyor { surface, speed_mps: 0.0, travel_m: 0.0, time_s: 0.0, vibration: None })
    }

    /// Pose of the surface body after `travel` m, shifted by `offset`: its
    /// downstream end starts at belt y = +1 and its upstream end stays behind
    /// belt y = -1 for `MAX_TRAVEL_M`.
    fn surface_pose(travel_m: f64, offset: &Vector3<f64>) -> Isometry3<f64> {
        let center_y = BELT_LENGTH_M / 2.0 - SURFACE_LENGTH_M / 2.0 + travel_m;
        let c = belt_frame() * Point3::new(0.0, center_y, -BELT_TOP_Z_M / 2.0) + offset;
        Isometry3::from_parts(Translation3::from(c.coords), UnitQuaternion::identity())
    }

    /// Starts an episode: surface back to its start, new speed and vibration.
    pub fn reset(&mut self, world: &mut World, speed_mps: f64, vibration: Option<(Vibration, f64)>) -> Result<()> {
        self.speed_mps = speed_mps;
        self.travel_m = 0.0;
        self.time_s = 0.0;
        self.vibration = vibration.filter(|(v, _)| v.mode == VibrationMode::Body && v.amplitude_m > 0.0);
        world.teleport_body(self.surface, &Conveyor::surface_pose(0.0, &self.offset_at(0.0)))
    }

    /// Belt speed (m/s).
    pub fn speed_mps(&self) -> f64 {
        self.speed_mps
    }

    /// How far the surface has moved since it was last put back (m).
    pub fn travel_m(&self) -> f64 {
        self.travel_m
    }

    fn offset_at(&self, t: f64) -> Vector3<f64> {
        self.vibration.map(|(v, phase)| v.offset(t, phase)).unwrap_or_else(Vector3::zeros)
    }

    /// Places the surface where it must be at the end of the next step; call
    /// right before `World::step`. Bullet derives the surface velocity from it.
    pub fn advance(&mut self, world: &mut World) -> Result<()> {
        let dt = world.dt_s();
        if self.travel_m + self.speed_mps * dt > MAX_TRAVEL_M {
            // Jump back by a whole number of texture periods without sweeping:
            // objects on it lose their contact history for one step.
            self.travel_m -= REWIND_M;
            world.teleport_body(self.surface, &Conveyor::surface_pose(self.travel_m, &self.offset_at(self.time_s)))?;
        }
        self.travel_m += self.speed_mps * dt;
        self.time_s += dt;
        world.set_body_pose(self.surface, &Conveyor::surface_pose(self.travel_m, &self.offset_at(self.time_s)))
    }
}
