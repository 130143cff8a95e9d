//! The [`World`]: one Bullet world with PyBullet 3.2.7's settings, and the
//! plumbing that turns shim status codes into typed errors.
use std::ffi::CStr;
use std::marker::PhantomData;
use std::ptr::NonNull;

use bullet_sys as sys;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{PhysicsError, Result};

/// Engine settings. `Default` gives PyBullet 3.2.7's values
/// (PhysicsServerCommandProcessor::createEmptyDynamicsWorld), with gravity on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldParams {
    /// Where the settings left unset come from (default `parity`; `fast`:
    /// `crate::config::FAST_PHYSICS`, for training only).
    pub profile: PhysicsProfile,
    /// Gravity in m/s^2 (default [0, 0, -9.81]; PyBullet starts at zero).
    pub gravity_mps2: [f64; 3],
    /// Fixed step in s (default 1/240).
    pub dt_s: f64,
    /// Sequential-impulse iterations (default 50).
    pub solver_iterations: u32,
    /// ERP of non-contact constraints (default 0.2).
    pub erp: f64,
    /// ERP of contacts, Bullet's `m_erp2` (default 0.08).
    pub contact_erp: f64,
    /// ERP of friction rows (default 0.2).
    pub friction_erp: f64,
    /// Allowed penetration in m, `m_linearSlop` (default 1e-5).
    pub linear_slop_m: f64,
    /// Warm-starting factor (default 0.1).
    pub warmstarting_factor: f64,
    /// Least-squares residual at which iterations stop early (default 1e-7).
    pub residual_threshold: f64,
    /// Split impulse for rigid-body contacts (default true).
    pub split_impulse: bool,
    /// Penetration below which split impulse is used, in m (default -0.04).
    pub split_impulse_penetration_threshold_m: f64,
    /// Speed below which restitution is ignored, in m/s (default 0.2).
    pub restitution_velocity_threshold_mps: f64,
    /// Contact breaking threshold in m (default 0.02). Process-wide in Bullet.
    pub contact_breaking_threshold_m: f64,
    /// The time step the motors' position gains are meant at, in s (default
    /// none: PyBullet's). A POSITION_CONTROL gain kp is the fraction of the
    /// position error a motor corrects in one step (Bullet's joint motor asks
    /// for the velocity kp * error / dt), so the same kp at a longer step
    /// makes a slower arm per second. Set, the gains are rescaled to this
    /// world's step so that the motors correct the same fraction per second
    /// as at that step ([`WorldParams::position_gain`]).
    pub motor_gain_dt_s: Option<f64>,
}

/// A `[physics]` table's starting point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhysicsProfile {
    /// PyBullet 3.2.7's settings: what every evaluation, table and golden test runs.
    #[default]
    Parity,
    /// Cheaper settings whose policies keep their success under parity physics.
    Fast,
}

impl Default for WorldParams {
    fn default() -> Self {
        let mut raw = sys::bs_world_params::default();
        // SAFETY: fills a plain struct we own; the function only writes to it.
        unsafe { sys::bs_world_default_params(&mut raw) };
        WorldParams {
            profile: PhysicsProfile::Parity,
            gravity_mps2: raw.gravity,
            dt_s: raw.fixed_dt_s,
            solver_iterations: raw.num_solver_iterations as u32,
            erp: raw.erp,
            contact_erp: raw.contact_erp,
            friction_erp: raw.friction_erp,
            linear_slop_m: raw.linear_slop,
            warmstarting_factor: raw.warmstarting_factor,
            residual_threshold: raw.residual_threshold,
            split_impulse: raw.split_impulse != 0,
            split_impulse_penetration_threshold_m: raw.split_impulse_penetration_threshold,
            restitution_velocity_threshold_mps: raw.restitution_velocity_threshold,
            contact_breaking_threshold_m: raw.contact_breaking_threshold,
            motor_gain_dt_s: None,
        }
    }
}

impl WorldParams {
    /// Checks every value before a world is built from it.
    pub fn validate(&self) -> Result<()> {
        if !(self.dt_s > 0.0 && self.dt_s <= 0.1) {
            return Err(PhysicsError::invalid("dt_s", format!("{} s is not in (0, 0.1]", self.dt_s)));
        }
        if self.solver_iterations == 0 || self.solver_iterations > 10_000 {
            return Err(PhysicsError::invalid("solver_iterations", "must be in 1..=10000"));
        }
        if self.gravity_mps2.iter().any(|g| !g.is_finite()) {
            return Err(PhysicsError::invalid("gravity_mps2", "must be finite"));
        }
        for (field, v) in [
            ("erp", self.erp),
            ("contact_erp", self.contact_erp),
            ("friction_erp", self.friction_erp),
            ("warmstarting_factor", self.warmstarting_factor),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(PhysicsError::invalid(field, format!("{v} is not in [0, 1]")));
            }
        }
        for (field, v) in [
            ("linear_slop_m", self.linear_slop_m),
            ("residual_threshold", self.residual_threshold),
            ("restitution_velocity_threshold_mps", self.restitution_velocity_threshold_mps),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(PhysicsError::invalid(field, format!("{v} must be >= 0")));
            }
        }
        if !self.split_impulse_penetration_threshold_m.is_finite() {
            return Err(PhysicsError::invalid("split_impulse_penetration_threshold_m", "must be finite"));
        }
        if !(self.contact_breaking_threshold_m > 0.0) {
            return Err(PhysicsError::invalid("contact_breaking_threshold_m", "must be > 0"));
        }
        if let Some(at) = self.motor_gain_dt_s {
            if !(at > 0.0 && at <= 0.1) {
                return Err(PhysicsError::invalid("motor_gain_dt_s", format!("{at} s is not in (0, 0.1]")));
            }
        }
        Ok(())
    }

    /// A position gain given per step of `motor_gain_dt_s`, for a step of
    /// `dt_s`: `1 - (1 - kp)^(dt_s / motor_gain_dt_s)`, the error left after
    /// one second the same at both steps; `kp` itself, bit for bit, when no
    /// gain step is set or it is this world's. `World::motor_control`
    /// applies it to every gain it is given.
    pub fn position_gain(&self, kp: f64) -> f64 {
        self.gain_ratio().map_or(kp, |r| 1.0 - (1.0 - kp).powf(r))
    }

    /// `dt_s / motor_gain_dt_s` when the gains are meant at another step.
    pub(super) fn gain_ratio(&self) -> Option<f64> {
        self.motor_gain_dt_s.filter(|&at| at != self.dt_s).map(|at| self.dt_s / at)
    }

    fn to_raw(&self) -> sys::bs_world_params {
        sys::bs_world_params {
            gravity: self.gravity_mps2,
            fixed_dt_s: self.dt_s,
            num_solver_iterations: self.solver_iterations as i32,
            erp: self.erp,
            contact_erp: self.contact_erp,
            friction_erp: self.friction_erp,
            linear_slop: self.linear_slop_m,
            warmstarting_factor: self.warmstarting_factor,
            residual_threshold: self.residual_threshold,
            split_impulse: self.split_impulse as i32,
            split_impulse_penetration_threshold: self.split_impulse_penetration_threshold_m,
            restitution_velocity_threshold: self.restitution_velocity_threshold_mps,
            contact_breaking_threshold: self.contact_breaking_threshold_m,
            filter_mode_or: 1,
        }
    }
}

/// Turns a shim status into a `Result`, reading the thread's last error.
pub(crate) fn check(call: &'static str, status: i32) -> Result<()> {
    if status == 0 {
        return Ok(());
    }
    // SAFETY: bs_last_error returns a pointer to a thread-local NUL-terminated
    // string that stays valid until the next shim call on this thread; we copy
    // it before making another call.
    let message = unsafe { CStr::from_ptr(sys::bs_last_error()) }.to_string_lossy().into_owned();
    Err(match status {
        sys::BS_ERR_INVALID => PhysicsError::InvalidArgument { call, message },
        sys::BS_ERR_NOT_FOUND => PhysicsError::NotFound { call, message },
        _ => PhysicsError::Engine { call, message },
    })
}

/// One Bullet world. Owns every shape, body and multibody created in it and
/// frees them in `Drop`. `Send` (one world may move to a worker thread) but not
/// `Sync`: a world is stepped by one thread at a time.
pub struct World {
    raw: NonNull<sys::bs_world>,
    params: WorldParams,
    _not_sync: PhantomData<std::cell::Cell<()>>,
}

// SAFETY: a bs_world owns all of its Bullet objects and shares no mutable state
// with other worlds except Bullet's statistics counters and the two margins the
// shim sets under a mutex; moving it to another thread is sound.
unsafe impl Send for World {}

impl World {
    /// A world with the given settings.
    pub fn new(params: &WorldParams) -> Result<World> {
        params.validate()?;
        let raw_params = params.to_raw();
        let mut out: *mut sys::bs_world = std::ptr::null_mut();
        // SAFETY: raw_params and out are valid for the call; the shim writes a
        // new world pointer to `out` or leaves it null on failure.
        check("bs_world_create", unsafe { sys::bs_world_create(&raw_params, &mut out) })?;
        let raw =
            NonNull::new(out).ok_or_else(|| PhysicsError::Engine { call: "bs_world_create", message: "returned a null world".into() })?;
        Ok(World { raw, params: params.clone(), _not_sync: PhantomData })
    }

    /// A world with PyBullet's defaults and gravity -9.81 m/s^2 on z.
    pub fn with_defaults() -> Result<World> {
        World::new(&WorldParams::default())
    }

    pub(crate) fn ptr(&self) -> *mut sys::bs_world {
        self.raw.as_ptr()
    }

    /// The settings this world was built with.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// Fixed time step in s.
    pub fn dt_s(&self) -> f64 {
        self.params.dt_s
    }

    /// Simulated time in s since creation.
    pub fn time_s(&self) -> f64 {
        self.steps_taken() as f64 * self.params.dt_s
    }

    /// Changes gravity (m/s^2) for every body.
    pub fn set_gravity(&mut self, gravity_mps2: Vector3<f64>) -> Result<()> {
        let g = [gravity_mps2.x, gravity_mps2.y, gravity_mps2.z];
        // SAFETY: world pointer is live for &mut self; g outlives the call.
        check("bs_world_set_gravity", unsafe { sys::bs_world_set_gravity(self.ptr(), g.as_ptr()) })?;
        self.params.gravity_mps2 = g;
        Ok(())
    }

    /// One step of `dt_s`, as PyBullet's `stepSimulation()`.
    pub fn step(&mut self) -> Result<()> {
        // SAFETY: world pointer is live and exclusively borrowed.
        check("bs_world_step", unsafe { sys::bs_world_step(self.ptr()) })
    }

    /// Steps taken since creation.
    pub fn steps_taken(&self) -> u64 {
        // SAFETY: world pointer is live; the call only reads a counter.
        unsafe { sys::bs_world_step_count(self.ptr()) as u64 }
    }
}

impl Drop for World {
    fn drop(&mut self) {
        // SAFETY: we own the pointer; nothing uses it after this.
        unsafe { sys::bs_world_destroy(self.raw.as_ptr()) };
    }
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("steps", &self.steps_taken()).finish()
    }
}
