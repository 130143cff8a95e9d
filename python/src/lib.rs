//! The Python face of beltgrasp: `beltgrasp._native`, the simulator's env
//! and vector env over the libtorch-free library. The Gymnasium classes in
//! `beltgrasp/` wrap these; this module converts and releases the GIL, and
//! owns no logic of its own.
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use beltgrasp::config::Config;
use beltgrasp::env::{AutoReset, EnvSpec, GraspEnv, ObsLayout, VecEnv, ACT_DIM};
use beltgrasp::render::{cell_scene, Frame, Renderer, RobotVisuals};
use beltgrasp::robot::Panda;
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

create_exception!(_native, ConfigError, PyValueError, "A config that cannot be read or has a bad field (the message names it).");
create_exception!(_native, EnvError, PyRuntimeError, "The simulator failed (the message says where).");

fn env_error(e: impl std::fmt::Display) -> PyErr {
    EnvError::new_err(e.to_string())
}

/// The config a Python caller gave: None (the embedded default), a TOML
/// file's path, or a dict with the fields of configs/*.toml.
fn config_of(config: Option<&Bound<'_, PyAny>>) -> PyResult<Config> {
    let Some(obj) = config else { return Ok(Config::embedded()) };
    if obj.is_instance_of::<PyDict>() {
        let value: serde_json::Value =
            pythonize::depythonize(obj).map_err(|e| ConfigError::new_err(format!("invalid config dict: {e}")))?;
        let table = toml::Value::try_from(value).map_err(|e| ConfigError::new_err(format!("invalid config dict: {e}")))?;
        let text = toml::to_string(&table).map_err(|e| ConfigError::new_err(format!("invalid config dict: {e}")))?;
        return Config::parse(Path::new("<config dict>"), &text).map_err(|e| ConfigError::new_err(e.to_string()));
    }
    let path: PathBuf = obj.extract().map_err(|_| ConfigError::new_err("config must be None, a path to a TOML file or a dict"))?;
    Config::load(&path).map_err(|e| ConfigError::new_err(e.to_string()))
}

fn spec_of(config: &Config) -> EnvSpec {
    EnvSpec { physics: config.physics.clone(), scene: config.scene.clone(), env: config.env.clone(), pick: config.pick_place }
}

fn panda_of(config: &Config) -> PyResult<Arc<Panda>> {
    let path = config.assets.panda_urdf_path();
    Panda::load(&path).map(Arc::new).map_err(|e| {
        EnvError::new_err(format!(
            "loading the Panda from {} (run tools/setup.sh, or set BELTGRASP_ASSETS to the assets folder): {e}",
            path.display()
        ))
    })
}

/// A seed from the operating system, for a first reset without one.
fn fresh_seed() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0));
    h.finish()
}

/// The OSMesa camera of `rgb_array` rendering.
struct Camera {
    renderer: Renderer,
    visuals: RobotVisuals,
    frame: Frame,
}

impl Camera {
    fn new(config: &Config, panda: &Panda) -> PyResult<Camera> {
        let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m).map_err(env_error)?;
        let renderer = Renderer::configured(&config.render).map_err(env_error)?;
        Ok(Camera { renderer, visuals, frame: Frame::default() })
    }

    /// The env's cell now, as an RGB8 array of shape (height, width, 3).
    fn draw<'py>(&mut self, py: Python<'py>, env: &mut GraspEnv) -> PyResult<Bound<'py, PyAny>> {
        let Camera { renderer, visuals, frame } = self;
        py.detach(|| -> Result<(), String> {
            let cell = env.cell_mut();
            cell.world.forward_kinematics(cell.panda.spawned.handle).map_err(|e| e.to_string())?;
            let cell = env.cell();
            renderer.set_scene(&cell_scene(cell, visuals).map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
            renderer.render(&cell.world, cell.conveyor.travel_m(), frame).map_err(|e| e.to_string())
        })
        .map_err(env_error)?;
        let (h, w) = (frame.height as usize, frame.width as usize);
        Ok(frame.rgb.clone().into_pyarray(py).reshape([h, w, 3])?.into_any())
    }
}

/// One environment: the conveyor cell, its episode and its perception model.
#[pyclass(module = "beltgrasp._native")]
struct Env {
    inner: Mutex<EnvState>,
    #[pyo3(get)]
    obs_dim: usize,
    #[pyo3(get)]
    act_dim: usize,
    /// Seconds of simulated time per step.
    #[pyo3(get)]
    control_dt_s: f64,
}

struct EnvState {
    env: GraspEnv,
    layout: ObsLayout,
    camera: Option<Camera>,
    /// The seed of the last `reset(seed)` and the episodes since it.
    seed: Option<u64>,
    episode: u64,
}

impl Env {
    fn state(&self) -> MutexGuard<'_, EnvState> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

fn obs_array<'py>(py: Python<'py>, obs: &beltgrasp::env::Observation, layout: ObsLayout) -> Bound<'py, PyArray1<f32>> {
    obs.to_vec(layout).into_pyarray(py)
}

#[pymethods]
impl Env {
    /// `config`: None, a TOML path or a dict; `render`: make the camera for `render()`.
    #[new]
    #[pyo3(signature = (config=None, render=false))]
    fn new(config: Option<&Bound<'_, PyAny>>, render: bool) -> PyResult<Env> {
        let config = config_of(config)?;
        let panda = panda_of(&config)?;
        let camera = if render { Some(Camera::new(&config, &panda)?) } else { None };
        let env = GraspEnv::new(panda, &spec_of(&config)).map_err(env_error)?;
        let layout = config.env.observation;
        let control_dt_s = config.env.control_dt_s(config.physics.dt_s);
        Ok(Env {
            inner: Mutex::new(EnvState { env, layout, camera, seed: None, episode: 0 }),
            obs_dim: layout.dim(),
            act_dim: ACT_DIM,
            control_dt_s,
        })
    }

    /// The observation space's bounds (float32 arrays).
    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let space = self.state().env.observation_space();
        (space.low.into_pyarray(py), space.high.into_pyarray(py))
    }

    /// Starts an episode: with `seed`, the first of that seed's sequence;
    /// without, the next of the last seed's (a fresh seed the first time).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyAny>)> {
        let mut s = self.state();
        let st = &mut *s;
        match seed {
            Some(seed) => (st.seed, st.episode) = (Some(seed), 0),
            None if st.seed.is_none() => (st.seed, st.episode) = (Some(fresh_seed()), 0),
            None => st.episode += 1,
        }
        let episode_seed = beltgrasp::env::episode_seed(st.seed.expect("set above"), 0, st.episode);
        let env = &mut st.env;
        let (obs, info) = py.detach(|| env.reset(episode_seed)).map_err(env_error)?;
        Ok((obs_array(py, &obs, st.layout), pythonize::pythonize(py, &flat_info(&info)?)?))
    }

    /// One action (7 float32 in [-1, 1]): (obs, reward, terminated, truncated, info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyAny>)> {
        let action = action.as_slice()?.to_vec();
        let mut s = self.state();
        let st = &mut *s;
        let env = &mut st.env;
        let step = py.detach(|| env.step(&action)).map_err(env_error)?;
        Ok((
            obs_array(py, &step.obs, st.layout),
            step.reward,
            step.terminated,
            step.truncated,
            pythonize::pythonize(py, &flat_info(&step.info)?)?,
        ))
    }

    /// The camera frame of the cell now, uint8 (height, width, 3); needs `render=True`.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut s = self.state();
        let st = &mut *s;
        let camera = st.camera.as_mut().ok_or_else(|| EnvError::new_err("render() needs the env made with render=True"))?;
        camera.draw(py, &mut st.env)
    }
}

/// N environments stepped on Rust threads with the GIL released.
#[pyclass(module = "beltgrasp._native", name = "VecEnv")]
struct PyVecEnv {
    inner: Mutex<VecState>,
    #[pyo3(get)]
    num_envs: usize,
    #[pyo3(get)]
    obs_dim: usize,
    #[pyo3(get)]
    control_dt_s: f64,
    /// Parsed once from `autoreset` ("next_step" or "same_step").
    mode: AutoReset,
}

struct VecState {
    vec: VecEnv,
    cameras: Vec<Camera>,
}

impl PyVecEnv {
    fn state(&self) -> MutexGuard<'_, VecState> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Resets every env (reseeded first when `seed` is given), the GIL released.
    fn reset_all(&self, py: Python<'_>, seed: Option<u64>) -> PyResult<MutexGuard<'_, VecState>> {
        let mut s = self.state();
        let vec = &mut s.vec;
        if let Some(seed) = seed {
            vec.reseed(seed);
        }
        py.detach(|| vec.reset()).map_err(env_error)?;
        Ok(s)
    }

    /// Steps every env with one action each ((N, 7)), the GIL released.
    fn step_all(&self, py: Python<'_>, actions: &PyReadonlyArray2<'_, f32>) -> PyResult<MutexGuard<'_, VecState>> {
        let actions = actions.as_slice()?.to_vec();
        let mut s = self.state();
        let vec = &mut s.vec;
        if actions.len() != vec.num_envs() * ACT_DIM {
            return Err(PyValueError::new_err(format!("actions hold {} values, expected {} x {ACT_DIM}", actions.len(), vec.num_envs())));
        }
        py.detach(|| vec.step(&actions)).map_err(env_error)?;
        Ok(s)
    }
}

/// `rows` floats per env of a VecEnv buffer as an (N, rows) array that owns
/// the buffer (the VecEnv writes the next step into a new one).
fn take_rows<'py>(py: Python<'py>, buf: &mut Vec<f32>, rows: usize) -> PyResult<Bound<'py, PyAny>> {
    let fresh = vec![0.0; buf.len()];
    let n = buf.len() / rows;
    Ok(std::mem::replace(buf, fresh).into_pyarray(py).reshape([n, rows])?.into_any())
}

fn infos_list<'py, T: serde::Serialize>(py: Python<'py>, infos: &[Option<T>]) -> PyResult<Bound<'py, PyList>> {
    let items = infos.iter().map(|i| match i {
        Some(i) => Ok(pythonize::pythonize(py, &flat_info(i)?)?),
        None => Ok(py.None().into_bound(py)),
    });
    PyList::new(py, items.collect::<PyResult<Vec<_>>>()?)
}

/// Gymnasium's batched info (`VectorEnv._add_info`) of one info per env
/// (None where an env has none): for each key an array over the envs (bool,
/// int64, uint64 past int64, float64, (N, k) float64 for vectors, object
/// otherwise) and its `_key` mask, built here rather than key by key in Python.
fn batched_info<'py>(py: Python<'py>, infos: &[Option<serde_json::Value>]) -> PyResult<Bound<'py, PyDict>> {
    use serde_json::Value;
    let n = infos.len();
    let out = PyDict::new(py);
    let mut keys: Vec<&String> = Vec::new();
    for info in infos.iter().flatten() {
        if let Value::Object(m) = info {
            for k in m.keys() {
                if !keys.contains(&k) {
                    keys.push(k);
                }
            }
        }
    }
    for key in keys {
        let values: Vec<Option<&Value>> = infos.iter().map(|i| i.as_ref().and_then(|v| v.get(key))).collect();
        let mask: Vec<bool> = values.iter().map(Option::is_some).collect();
        let present = || values.iter().flatten().copied();
        let array: Bound<'py, PyAny> = if present().all(Value::is_boolean) {
            values.iter().map(|v| v.and_then(Value::as_bool).unwrap_or(false)).collect::<Vec<_>>().into_pyarray(py).into_any()
        } else if present().all(|v| v.is_u64() || v.is_i64()) {
            if present().all(Value::is_i64) {
                values.iter().map(|v| v.and_then(Value::as_i64).unwrap_or(0)).collect::<Vec<_>>().into_pyarray(py).into_any()
            } else {
                values.iter().map(|v| v.and_then(Value::as_u64).unwrap_or(0)).collect::<Vec<_>>().into_pyarray(py).into_any()
            }
        } else if present().all(Value::is_number) {
            values.iter().map(|v| v.and_then(Value::as_f64).unwrap_or(0.0)).collect::<Vec<_>>().into_pyarray(py).into_any()
        } else if let Some(k) = present()
            .next()
            .and_then(Value::as_array)
            .map(Vec::len)
            .filter(|_| present().all(|v| v.as_array().is_some_and(|a| a.iter().all(Value::is_number))))
        {
            let mut flat = vec![0.0f64; n * k];
            for (i, v) in values.iter().enumerate() {
                if let Some(a) = v.and_then(Value::as_array) {
                    for (j, x) in a.iter().take(k).enumerate() {
                        flat[i * k + j] = x.as_f64().unwrap_or(0.0);
                    }
                }
            }
            flat.into_pyarray(py).reshape([n, k])?.into_any()
        } else {
            let objects = values
                .iter()
                .map(|v| Ok(pythonize::pythonize(py, &v.unwrap_or(&Value::Null))?.unbind()))
                .collect::<PyResult<Vec<Py<PyAny>>>>()?;
            objects.into_pyarray(py).into_any()
        };
        out.set_item(key, array)?;
        out.set_item(format!("_{key}"), mask.into_pyarray(py))?;
    }
    Ok(out)
}

fn json_of<T: serde::Serialize>(v: &Option<T>) -> PyResult<Option<serde_json::Value>> {
    v.as_ref().map(flat_info).transpose()
}

/// An info with no nested dicts, as Gymnasium's vector envs need (their
/// `_add_info` cannot batch a key that holds a dict in one env and None in
/// another): a tagged value becomes its tag under its own key, None when
/// absent, and its fields sit beside it as `key_field` (present only with
/// it), recursively. The tag is the `kind` field (`collision`, `blowup`) or
/// the one key of an externally tagged enum (`pick_place_miss`:
/// `{"collision": {...}}` gives "collision", `pick_place_miss_collision` =
/// its kind and `pick_place_miss_collision_link`).
fn flat_info<T: serde::Serialize>(info: &T) -> PyResult<serde_json::Value> {
    use serde_json::{Map, Value};
    fn put(out: &mut Map<String, Value>, key: String, value: Value) -> PyResult<()> {
        match value {
            Value::Object(mut fields) => {
                if let Some(kind) = fields.remove("kind") {
                    insert(out, key.clone(), kind)?;
                } else if fields.len() == 1 {
                    let tag = fields.keys().next().cloned().unwrap_or_default();
                    insert(out, key.clone(), Value::String(tag))?;
                }
                for (field, v) in fields {
                    put(out, format!("{key}_{field}"), v)?;
                }
                Ok(())
            }
            v => insert(out, key, v),
        }
    }
    fn insert(out: &mut Map<String, Value>, key: String, value: Value) -> PyResult<()> {
        match out.insert(key.clone(), value) {
            Some(_) => Err(EnvError::new_err(format!("info: two fields flatten to the same key {key:?}"))),
            None => Ok(()),
        }
    }
    let Value::Object(m) = serde_json::to_value(info).map_err(env_error)? else {
        return Err(EnvError::new_err("an info that is not a map"));
    };
    let mut out = Map::new();
    for (key, value) in m {
        put(&mut out, key, value)?;
    }
    Ok(Value::Object(out))
}

#[pymethods]
impl PyVecEnv {
    /// `num_envs` envs of `config` on `threads` worker threads; episode seeds
    /// from (seed, env index, episode count), so the same seed and N give the
    /// same episodes whatever the threads.
    #[new]
    #[pyo3(signature = (config=None, num_envs=1, threads=1, seed=0, autoreset="next_step", render=false))]
    fn new(
        config: Option<&Bound<'_, PyAny>>,
        num_envs: usize,
        threads: usize,
        seed: u64,
        autoreset: &str,
        render: bool,
    ) -> PyResult<PyVecEnv> {
        let mode = match autoreset {
            "next_step" => AutoReset::NextStep,
            "same_step" => AutoReset::SameStep,
            other => return Err(PyValueError::new_err(format!("autoreset {other:?} is not \"next_step\" or \"same_step\""))),
        };
        if num_envs == 0 || threads == 0 {
            return Err(PyValueError::new_err("num_envs and threads must be at least 1"));
        }
        let config = config_of(config)?;
        let panda = panda_of(&config)?;
        let cameras = if render { (0..num_envs).map(|_| Camera::new(&config, &panda)).collect::<PyResult<Vec<_>>>()? } else { vec![] };
        let vec = VecEnv::new(panda, &spec_of(&config), num_envs, threads, seed).map_err(env_error)?.with_autoreset(mode);
        Ok(PyVecEnv {
            inner: Mutex::new(VecState { vec, cameras }),
            num_envs,
            obs_dim: config.env.observation.dim(),
            control_dt_s: config.env.control_dt_s(config.physics.dt_s),
            mode,
        })
    }

    /// "next_step" or "same_step".
    #[getter]
    fn autoreset(&self) -> &'static str {
        match self.mode {
            AutoReset::NextStep => "next_step",
            AutoReset::SameStep => "same_step",
        }
    }

    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let space = self.state().vec.env(0).observation_space();
        (space.low.into_pyarray(py), space.high.into_pyarray(py))
    }

    /// Resets every env (with `seed`, the episode seeds start over from it):
    /// (obs (N, obs_dim), reset infos, one dict per env).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyList>)> {
        let mut s = self.reset_all(py, seed)?;
        let vec = &mut s.vec;
        let d = vec.obs_dim();
        Ok((take_rows(py, &mut vec.obs, d)?, infos_list(py, &vec.reset_infos)?))
    }

    /// One action per env ((N, 7) float32): (obs, rewards, terminated,
    /// truncated, step infos, reset infos, final obs); an info is None for
    /// an env that did not step (or reset) in this call.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyList>,
        Bound<'py, PyList>,
        Bound<'py, PyAny>,
    )> {
        let mut s = self.step_all(py, &actions)?;
        let vec = &mut s.vec;
        let d = vec.obs_dim();
        let rewards: Vec<f64> = vec.rewards.iter().map(|r| f64::from(*r)).collect();
        Ok((
            take_rows(py, &mut vec.obs, d)?,
            rewards.into_pyarray(py),
            vec.terminated.clone().into_pyarray(py),
            vec.truncated.clone().into_pyarray(py),
            infos_list(py, &vec.infos)?,
            infos_list(py, &vec.reset_infos)?,
            take_rows(py, &mut vec.final_obs, d)?,
        ))
    }

    /// `step` with the infos as Gymnasium's vector envs batch them: (obs,
    /// rewards, terminated, truncated, info). Each env contributes its step
    /// info, or its reset info where it started an episode; under SAME_STEP
    /// the ended envs' last observations and step infos are in `final_obs`
    /// and `final_info` (with their masks), as Gymnasium's SyncVectorEnv does.
    #[allow(clippy::type_complexity)]
    fn step_batched<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyDict>)>
    {
        let mut s = self.step_all(py, &actions)?;
        let vec = &mut s.vec;
        let n = vec.num_envs();
        let steps = vec.infos.iter().map(json_of).collect::<PyResult<Vec<_>>>()?;
        let resets = vec.reset_infos.iter().map(json_of).collect::<PyResult<Vec<_>>>()?;
        let same_step = self.mode == AutoReset::SameStep;
        // Under SAME_STEP an env that ended also reset: its step info goes to final_info.
        let ended: Vec<bool> = (0..n).map(|i| same_step && resets[i].is_some() && steps[i].is_some()).collect();
        let top: Vec<Option<serde_json::Value>> =
            (0..n).map(|i| if resets[i].is_some() { resets[i].clone() } else { steps[i].clone() }).collect();
        let info = batched_info(py, &top)?;
        let d = vec.obs_dim();
        if ended.iter().any(|e| *e) {
            let finals: Vec<Option<serde_json::Value>> = (0..n).map(|i| if ended[i] { steps[i].clone() } else { None }).collect();
            info.set_item("final_info", batched_info(py, &finals)?)?;
            info.set_item("_final_info", ended.clone().into_pyarray(py))?;
            let final_obs = vec
                .final_obs
                .chunks(d)
                .zip(&ended)
                .map(|(o, e)| if *e { o.to_vec().into_pyarray(py).into_any().unbind() } else { py.None() })
                .collect::<Vec<Py<PyAny>>>();
            info.set_item("final_obs", final_obs.into_pyarray(py))?;
            info.set_item("_final_obs", ended.into_pyarray(py))?;
        }
        let rewards: Vec<f64> = vec.rewards.iter().map(|r| f64::from(*r)).collect();
        Ok((
            take_rows(py, &mut vec.obs, d)?,
            rewards.into_pyarray(py),
            vec.terminated.clone().into_pyarray(py),
            vec.truncated.clone().into_pyarray(py),
            info,
        ))
    }

    /// `reset` with the reset infos batched as Gymnasium's vector envs do.
    #[pyo3(signature = (seed=None))]
    fn reset_batched<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let mut s = self.reset_all(py, seed)?;
        let vec = &mut s.vec;
        let resets = vec.reset_infos.iter().map(json_of).collect::<PyResult<Vec<_>>>()?;
        let d = vec.obs_dim();
        Ok((take_rows(py, &mut vec.obs, d)?, batched_info(py, &resets)?))
    }

    /// Steps/s of this vector with uniform random actions drawn in Rust, no
    /// Python per step (what `beltgrasp bench env` measures): `steps` vector
    /// steps after a 50-step warm-up. Returns (env steps/s, episodes finished).
    fn rust_rate(&self, py: Python<'_>, steps: usize, seed: u64) -> PyResult<(f64, usize)> {
        let mut s = self.state();
        let vec = &mut s.vec;
        py.detach(|| -> Result<(f64, usize), beltgrasp::env::EnvError> {
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
            vec.random_steps(50, &mut rng)?;
            let t = std::time::Instant::now();
            let episodes = vec.random_steps(steps, &mut rng)?;
            Ok(((steps * vec.num_envs()) as f64 / t.elapsed().as_secs_f64(), episodes))
        })
        .map_err(env_error)
    }

    /// Each env's camera frame, uint8 (height, width, 3); needs `render=True`.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let mut s = self.state();
        let VecState { vec, cameras } = &mut *s;
        if cameras.is_empty() {
            return Err(EnvError::new_err("render() needs the vector env made with render=True"));
        }
        cameras.iter_mut().enumerate().map(|(i, c)| c.draw(py, vec.env_mut(i))).collect()
    }
}

/// `flat_info` of an info given as JSON text (for tests of the flattening).
#[pyfunction]
fn _flat_info_of_json(py: Python<'_>, json: &str) -> PyResult<Py<PyAny>> {
    let value: serde_json::Value = serde_json::from_str(json).map_err(env_error)?;
    Ok(pythonize::pythonize(py, &flat_info(&value)?)?.unbind())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_flat_info_of_json, m)?)?;
    m.add_class::<Env>()?;
    m.add_class::<PyVecEnv>()?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("EnvError", m.py().get_type::<EnvError>())?;
    m.add("OBS_DIM_PAPER", ObsLayout::Paper.dim())?;
    Ok(())
}
