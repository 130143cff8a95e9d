//! The conveyor cell: one world with the table, the Panda, the moving belt,
//! the placement bins and one object per episode. It knows which collider
//! plays which role, so contacts can be classified for the reward.
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::bins::Bin;
use super::config::{EpisodeSpec, VibrationMode};
use super::conveyor::{belt_to_world, Conveyor, BELT_LENGTH_M, BELT_TOP_Z_M};
use super::objects::{ObjectKind, ObjectShape, ObjectSpec};
use super::SceneError;
use crate::physics::{BodyHandle, BodyKind, ColliderRef, Contact, Material, RigidBodyDesc, ShapeDesc, ShapeHandle, World, WorldParams};
use crate::robot::Role;
use crate::robot::{Panda, PandaInstance};
use crate::robot::{FINGERS_OPEN_M, READY_Q};

/// The object of the current episode.
#[derive(Debug, Clone)]
pub struct CellObject {
    pub body: BodyHandle,
    shapes: Vec<ShapeHandle>,
    pub spec: ObjectSpec,
}

/// Where the object starts moving.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpawnVelocity {
    /// At rest: the belt has to bring it up to speed.
    Rest,
    /// Already riding at the belt's speed.
    Belt,
}

/// The object's state as the task sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObjectState {
    pub kind: ObjectKind,
    pub position: Point3<f64>,
    pub velocity_mps: Vector3<f64>,
    /// Yaw about z (rad, in (-pi, pi]).
    pub yaw_rad: f64,
    /// Top of the object (m, world z).
    pub top_z_m: f64,
    /// Centre of its footprint at the centre of mass's height (world): where a
    /// grasp should close (see `ObjectSpec::grasp_center_local`).
    pub grasp_center: Point3<f64>,
}

/// Adds a dynamic body for a catalogue object at `pose` (its centre of mass)
/// to any world: its collision shape, mass and friction. Returns the body and
/// the shape, which the caller frees after removing the body.
pub fn add_object_body(world: &mut World, spec: &ObjectSpec, pose: &Isometry3<f64>) -> Result<(BodyHandle, ShapeHandle), SceneError> {
    let shape = match &spec.shape {
        ObjectShape::Cylinder { radius_m, height_m } => {
            world.add_shape(&ShapeDesc::CylinderZ { radius_m: *radius_m, height_m: *height_m })?
        }
        ObjectShape::Box { size_m } => world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::from(*size_m) / 2.0 })?,
        ObjectShape::Hull { .. } => world.add_shape(&ShapeDesc::ConvexHull { points_m: spec.shape.hull_points().expect("hull") })?,
    };
    let mut desc = RigidBodyDesc::new(shape, BodyKind::Dynamic, spec.mass_kg, *pose);
    desc.material = Material { lateral_friction: spec.friction, ..Material::default() };
    Ok((world.add_body(&desc)?, shape))
}

/// The whole cell in one world.
pub struct Cell {
    pub world: World,
    pub panda: PandaInstance,
    pub table: BodyHandle,
    pub conveyor: Conveyor,
    pub bins: Vec<Bin>,
    object: Option<CellObject>,
    episode: Option<EpisodeSpec>,
    steps: u64,
}

/// Half side of the table slab (m).
pub const TABLE_HALF_M: f64 = 1.5;

/// Height above the belt at which objects are released at spawn (m).
const SPAWN_CLEARANCE_M: f64 = 0.0005;

impl Cell {
    /// Builds the cell: table (top at z = 0), Panda at the origin, belt, bins.
    /// The table is a 3 x 3 m slab rather than an infinite plane so that the
    /// broadphase does not pair it with every arm link at every step.
    pub fn new(panda: &Panda, params: &WorldParams) -> Result<Cell, SceneError> {
        let mut world = World::new(params)?;
        let slab = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::new(TABLE_HALF_M, TABLE_HALF_M, 0.05) })?;
        let table = world.add_body(&RigidBodyDesc::new(slab, BodyKind::Static, 0.0, Isometry3::translation(0.0, 0.0, -0.05)))?;
        let panda = panda.spawn(&mut world, Isometry3::identity())?;
        let conveyor = Conveyor::build(&mut world)?;
        let mut bins = Vec::new();
        for kind in ObjectKind::ALL {
            bins.push(Bin::build(&mut world, kind)?);
        }
        Ok(Cell { world, panda, table, conveyor, bins, object: None, episode: None, steps: 0 })
    }

    /// Starts an episode: arm at the ready pose with open fingers, belt at
    /// the episode's speed, the episode's object riding the belt.
    pub fn reset(&mut self, episode: &EpisodeSpec) -> Result<(), SceneError> {
        self.panda.reset(&mut self.world, &READY_Q, FINGERS_OPEN_M)?;
        self.conveyor.reset(&mut self.world, episode.speed_mps, episode.vibration.map(|v| (v, episode.vibration_phase_rad)))?;
        let z = BELT_TOP_Z_M + episode.object.shape.bottom_offset_m() + SPAWN_CLEARANCE_M;
        let p = belt_to_world(episode.along_m, episode.lateral_m, 0.0);
        let pose = Isometry3::from_parts(Translation3::new(p.x, p.y, z), UnitQuaternion::from_euler_angles(0.0, 0.0, episode.yaw_rad));
        self.spawn_object(&episode.object, &pose, SpawnVelocity::Belt)?;
        self.episode = Some(episode.clone());
        self.steps = 0;
        Ok(())
    }

    /// Replaces the current object by `spec` at `pose` (centre of mass).
    pub fn spawn_object(&mut self, spec: &ObjectSpec, pose: &Isometry3<f64>, velocity: SpawnVelocity) -> Result<BodyHandle, SceneError> {
        self.remove_object()?;
        let (body, shape) = add_object_body(&mut self.world, spec, pose)?;
        let shapes = vec![shape];
        if velocity == SpawnVelocity::Belt {
            self.world.set_body_velocity(body, Vector3::new(0.0, self.conveyor.speed_mps(), 0.0), Vector3::zeros())?;
        }
        self.object = Some(CellObject { body, shapes, spec: spec.clone() });
        Ok(body)
    }

    /// Removes the current object (and frees its shapes).
    pub fn remove_object(&mut self) -> Result<(), SceneError> {
        if let Some(obj) = self.object.take() {
            self.world.remove_body(obj.body)?;
            for s in obj.shapes {
                self.world.remove_shape(s)?;
            }
        }
        Ok(())
    }

    /// One physics step: the belt surface moves, then the world steps.
    pub fn step(&mut self) -> Result<(), SceneError> {
        self.conveyor.advance(&mut self.world)?;
        self.world.step()?;
        self.steps += 1;
        Ok(())
    }

    /// Time since the episode started (s).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.world.dt_s()
    }

    /// The episode being run, if any.
    pub fn episode(&self) -> Option<&EpisodeSpec> {
        self.episode.as_ref()
    }

    /// The current object.
    pub fn object(&self) -> Option<&CellObject> {
        self.object.as_ref()
    }

    /// The object's true state.
    pub fn object_state(&self) -> Result<Option<ObjectState>, SceneError> {
        let Some(obj) = &self.object else { return Ok(None) };
        let pose = self.world.body_pose(obj.body)?;
        let (v, _) = self.world.body_velocity(obj.body)?;
        let (_, _, yaw) = pose.rotation.euler_angles();
        let up = pose.rotation * Vector3::z();
        let top = pose.translation.z + (obj.spec.shape.height_m() - obj.spec.shape.bottom_offset_m()) * up.z.abs();
        let grasp_center = pose * Point3::from(obj.spec.grasp_center_local());
        Ok(Some(ObjectState {
            kind: obj.spec.kind,
            position: Point3::from(pose.translation.vector),
            velocity_mps: v,
            yaw_rad: yaw,
            top_z_m: top,
            grasp_center,
        }))
    }

    /// What the episode's observation-mode vibration, if any, adds to the
    /// object's position as the camera sees it now (PAPER.md Table 5), m.
    pub fn observation_offset(&self) -> Vector3<f64> {
        self.episode
            .as_ref()
            .and_then(|ep| {
                ep.vibration.filter(|v| v.mode == VibrationMode::Observation).map(|v| v.offset(self.time_s(), ep.vibration_phase_rad))
            })
            .unwrap_or_else(Vector3::zeros)
    }

    /// The object's position as the camera sees it: the true position plus
    /// `observation_offset`.
    pub fn observed_object_position(&self) -> Result<Option<Point3<f64>>, SceneError> {
        Ok(self.object_state()?.map(|s| s.position + self.observation_offset()))
    }

    /// True when the object has left the visible belt run downstream or fell off.
    pub fn object_lost(&self) -> Result<bool, SceneError> {
        let Some(s) = self.object_state()? else { return Ok(true) };
        let belt = super::conveyor::belt_frame().inverse() * s.position;
        Ok(belt.y > BELT_LENGTH_M / 2.0 || s.position.z < BELT_TOP_Z_M * 0.5 && !self.bins.iter().any(|b| b.contains(&s.position)))
    }

    /// The role of a collider in the task, for contact classification.
    pub fn role_of(&self, c: ColliderRef) -> Role {
        match c {
            ColliderRef::Body(b) if b == self.table => Role::Table,
            ColliderRef::Body(b) if b == self.conveyor.surface => Role::Belt,
            ColliderRef::Body(b) if self.object.as_ref().is_some_and(|o| o.body == b) => Role::Object,
            ColliderRef::Body(b) if self.bins.iter().any(|bin| bin.body == b) => Role::Bin,
            ColliderRef::Link(mb, link) if mb == self.panda.spawned.handle => Role::Robot(link),
            _ => Role::Other,
        }
    }

    /// The bin of a class.
    pub fn bin_for(&self, kind: ObjectKind) -> &Bin {
        self.bins.iter().find(|b| b.kind == kind).expect("one bin per class")
    }

    /// All contact points of the last step.
    pub fn contacts(&self, out: &mut Vec<Contact>) -> Result<(), SceneError> {
        self.world.contacts(out)?;
        Ok(())
    }
}
