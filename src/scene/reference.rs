//! The reference scene (the one PyBullet was measured on): plane at z = 0,
//! the Panda fixed at the origin, a belt box 0.40 m wide x 2.0 m long x
//! 0.10 m tall whose near edge is at x = 0.30 m and which runs along +y, a
//! soda can (r 0.0225 m, h 0.107 m, 0.3 kg) standing on the belt centre, the
//! arm held at the ready pose under POSITION_CONTROL with the URDF effort
//! limits, fingers open at 0.04 m. Bodies are created in the order of
//! tools/reference/record_golden.py: plane, Panda, belt, can.
use nalgebra::{Isometry3, Vector3};

use super::SceneError;
use crate::physics::{BodyHandle, BodyKind, RigidBodyDesc, ShapeDesc, World, WorldParams};
use crate::robot::{Panda, PandaInstance};
use crate::robot::{FINGERS_OPEN_M, READY_Q};

/// Belt half extents (m): 0.40 wide (x), 2.0 long (y), 0.10 tall (z).
pub const BELT_HALF_EXTENTS_M: [f64; 3] = [0.2, 1.0, 0.05];
/// Belt centre (m): near edge at x = 0.30, top surface at z = 0.10.
pub const BELT_CENTER_M: [f64; 3] = [0.5, 0.0, 0.05];
/// Soda can (PAPER.md Table A2 in the reference scene's simplified form).
pub const CAN_RADIUS_M: f64 = 0.0225;
pub const CAN_HEIGHT_M: f64 = 0.107;
pub const CAN_MASS_KG: f64 = 0.3;

/// Handles of the reference scene's bodies.
#[derive(Debug, Clone)]
pub struct ReferenceScene {
    pub plane: BodyHandle,
    pub belt: BodyHandle,
    pub can: BodyHandle,
    pub panda: PandaInstance,
}

impl ReferenceScene {
    /// A new world holding the reference scene.
    pub fn new_world(panda: &Panda, params: &WorldParams) -> Result<(World, ReferenceScene), SceneError> {
        let mut world = World::new(params)?;
        let scene = ReferenceScene::build(&mut world, panda)?;
        Ok((world, scene))
    }

    /// Builds the scene in an empty world.
    pub fn build(world: &mut World, panda: &Panda) -> Result<ReferenceScene, SceneError> {
        let plane_shape = world.add_shape(&ShapeDesc::Plane { normal: Vector3::z(), constant_m: 0.0 })?;
        let plane = world.add_body(&RigidBodyDesc::new(plane_shape, BodyKind::Static, 0.0, Isometry3::identity()))?;
        let panda = panda.spawn(world, Isometry3::identity())?;
        let belt_shape = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::from(BELT_HALF_EXTENTS_M) })?;
        let belt_pose = Isometry3::translation(BELT_CENTER_M[0], BELT_CENTER_M[1], BELT_CENTER_M[2]);
        let belt = world.add_body(&RigidBodyDesc::new(belt_shape, BodyKind::Static, 0.0, belt_pose))?;
        let can_shape = world.add_shape(&ShapeDesc::CylinderZ { radius_m: CAN_RADIUS_M, height_m: CAN_HEIGHT_M })?;
        let top_z = BELT_CENTER_M[2] + BELT_HALF_EXTENTS_M[2];
        let can_pose = Isometry3::translation(BELT_CENTER_M[0], BELT_CENTER_M[1], top_z + CAN_HEIGHT_M / 2.0);
        let can = world.add_body(&RigidBodyDesc::new(can_shape, BodyKind::Dynamic, CAN_MASS_KG, can_pose))?;
        Ok(ReferenceScene { plane, belt, can, panda })
    }

    /// Commands the arm to hold the ready pose and the fingers to stay open
    /// (called before each step, as the PyBullet reference does).
    pub fn hold_ready(&self, world: &mut World) -> Result<(), SceneError> {
        self.panda.command_arm(world, &READY_Q)?;
        self.panda.command_fingers(world, FINGERS_OPEN_M, self.panda.finger_effort[0])?;
        Ok(())
    }
}
