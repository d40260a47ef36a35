//! `hrlnav._native`: the simulator and the trained agents for the Python package. The
//! Gymnasium and Stable-Baselines3 classes are Python (python/hrlnav/); this module holds
//! what they step and load:
//!
//! - [`Sim`]: a [`VecEnv`] whose step releases the GIL. Observations come out as numpy arrays
//!   `[N, …]` (`ranges`, `hits`, `far`, `near`, `velocity`, `odometry` since the episode's start
//!   (the steps' composed), `step_odometry` over the last step). `ranges`, `far`, `near`,
//!   `velocity` and `step_odometry` are views of the simulator's own buffers, two of them used
//!   in turn ([`VecEnv::swap_obs`]): no copy, and valid until the step after next. `hits` (u32
//!   there, u8 here) and `odometry` are small copies, as are the final observations.
//! - [`Policy`]: a trained agent from a run folder, acting on those arrays as `hrlnav eval`
//!   acts on the simulator's.

use std::path::PathBuf;

use anyhow::Context;
use burn::tensor::Device;
use numpy::ndarray::{Array1, Array2, ArrayD, ArrayViewD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use hrlnav::agent::flat::action_bounds;
use hrlnav::config::{BackendKind, Config, WorldKind};
use hrlnav::rl::ActionBounds;
use hrlnav::run::{AgentKind, RunFolder};
use hrlnav::sim::sensor::Observations;
use hrlnav::sim::sensor::gpu::GridReadback;
use hrlnav::sim::{Action, EpisodeInfo, FinalObservations, StepOutput, VecEnv};
use hrlnav::world::geometry::wrap_angle;

mod latents;

fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

fn runtime_error(e: anyhow::Error) -> PyErr {
    PyRuntimeError::new_err(format!("{e:#}"))
}

/// The config: TOML text over the embedded defaults (named `origin` in errors), or the
/// defaults; `world` overrides `world.kind`, `backend` `sim.backend`.
fn load_config(toml: Option<&str>, origin: &str, world: Option<&str>, backend: &str) -> anyhow::Result<(Config, WorldKind)> {
    let mut cfg = match toml {
        Some(text) => Config::from_toml_str(text, origin)?,
        None => Config::default(),
    };
    let kind = match world {
        Some(w) => serde_json::from_value::<WorldKind>(serde_json::Value::String(w.into()))
            .map_err(|_| anyhow::anyhow!("world `{w}` is not one of rooms, mazes, lab"))?,
        None => cfg.world.kind,
    };
    cfg.world.kind = kind;
    cfg.sim.backend = serde_json::from_value::<BackendKind>(serde_json::Value::String(backend.into()))
        .map_err(|_| anyhow::anyhow!("backend `{backend}` is not one of cpu, gpu, auto"))?;
    Ok((cfg, kind))
}

/// `N` envs of the simulator, autoresetting in the same step (the pool's own rule; the Python
/// `VectorEnv` builds next-step autoreset on [`Sim::step`]'s `holds`).
#[pyclass(unsendable, module = "hrlnav._native")]
pub struct Sim {
    pub(crate) env: VecEnv,
    bounds: ActionBounds,
    /// Each env's odometry since its episode's start, `[x, y, θ]` in the start's frame: the
    /// steps' odometry (noise included) composed.
    since: Vec<[f32; 3]>,
    actions: Vec<Action>,
    /// The observation buffer handed out last ([`VecEnv::swap_obs`]).
    spare: Observations,
    /// The config it was made from.
    cfg: Config,
    #[pyo3(get)]
    world: String,
}

/// `since` followed by one step's odometry `[dx, dy, dθ]` (in the frame before the step).
fn compose(since: [f32; 3], step: &[f32]) -> [f32; 3] {
    let (s, c) = since[2].sin_cos();
    [since[0] + c * step[0] - s * step[1], since[1] + s * step[0] + c * step[1], wrap_angle(since[2] + step[2])]
}

/// Numpy arrays of `obs`'s rows, with `since` as the odometry since the episodes' starts:
/// copies, or with `owner` views of `obs`'s buffers that keep `owner` alive.
fn obs_dict<'py>(
    py: Python<'py>,
    obs: &Observations,
    since: &[[f32; 3]],
    far: usize,
    near: usize,
    owner: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let n = obs.n;
    let d = PyDict::new(py);
    let array = |v: &[f32], shape: &[usize]| -> Bound<'py, PyAny> {
        let view = ArrayViewD::from_shape(IxDyn(shape), v).expect("shape fits");
        match owner {
            // SAFETY: `obs` is one of a `Sim`'s two observation buffers, which are never
            // reallocated (their sizes are fixed at its creation) and live as long as the `Sim`,
            // which the view's base keeps alive.
            Some(owner) => unsafe { PyArrayDyn::borrow_from_array(&view, owner.clone()) }.into_any(),
            None => view.to_owned().into_pyarray(py).into_any(),
        }
    };
    d.set_item("ranges", array(&obs.ranges, &[n, obs.beams]))?;
    let hits: Vec<u8> = obs.hits.iter().map(|&h| h as u8).collect();
    d.set_item("hits", ArrayD::from_shape_vec(IxDyn(&[n, obs.beams]), hits).expect("shape fits").into_pyarray(py))?;
    d.set_item("far", array(&obs.far, &[n, 2, far, far]))?;
    d.set_item("near", array(&obs.near, &[n, 2, near, near]))?;
    d.set_item("velocity", array(&obs.velocity, &[n, 2]))?;
    let since: Vec<f32> = since.iter().flatten().copied().collect();
    d.set_item("odometry", ArrayD::from_shape_vec(IxDyn(&[n, 3]), since).expect("shape fits").into_pyarray(py))?;
    d.set_item("step_odometry", array(&obs.odometry, &[n, 3]))?;
    Ok(d)
}

fn info_dict<'py>(py: Python<'py>, infos: &[&EpisodeInfo]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col = |f: &dyn Fn(&EpisodeInfo) -> f64| Array1::from_iter(infos.iter().map(|i| f(i)));
    d.set_item("success", Array1::from_iter(infos.iter().map(|i| i.success)).into_pyarray(py))?;
    d.set_item("collision", Array1::from_iter(infos.iter().map(|i| i.collision)).into_pyarray(py))?;
    d.set_item("timeout", Array1::from_iter(infos.iter().map(|i| i.timeout)).into_pyarray(py))?;
    d.set_item("steps", Array1::from_iter(infos.iter().map(|i| i.steps as i64)).into_pyarray(py))?;
    d.set_item("return", col(&|i| i.return_env as f64).into_pyarray(py))?;
    d.set_item("path_length", col(&|i| i.path_length as f64).into_pyarray(py))?;
    d.set_item("shortest_path", col(&|i| i.shortest_path.map_or(f64::NAN, |p| p as f64)).into_pyarray(py))?;
    Ok(d)
}

impl Sim {
    pub(crate) fn sizes(&self) -> (usize, usize) {
        let spec = self.env.spec();
        (spec.far.size as usize, spec.near.size as usize)
    }
}

#[pymethods]
impl Sim {
    /// `num_envs` envs of `world` (None: the config's `world.kind`) from `config` (TOML text
    /// over the embedded defaults, None for them; `origin` names it in errors), sensed by
    /// `backend` ("cpu", "gpu", "auto").
    #[new]
    #[pyo3(signature = (num_envs, world=None, config=None, origin="<config>", backend="auto"))]
    fn new(num_envs: usize, world: Option<&str>, config: Option<&str>, origin: &str, backend: &str) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let (cfg, kind) = load_config(config, origin, world, backend).map_err(value_error)?;
        let env = VecEnv::open(&cfg, kind, num_envs, GridReadback::Host).map_err(runtime_error)?;
        Ok(Self {
            spare: env.obs().clone(),
            bounds: action_bounds(env.robot()),
            since: vec![[0.0; 3]; num_envs],
            actions: vec![Action::default(); num_envs],
            world: kind.name().to_string(),
            cfg,
            env,
        })
    }

    /// The config as TOML: every field, as this simulator uses it.
    #[getter]
    fn config(&self) -> PyResult<String> {
        toml::to_string(&self.cfg).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.env.len()
    }

    #[getter]
    fn beams(&self) -> usize {
        self.env.spec().lidar.beams as usize
    }

    #[getter]
    fn far_size(&self) -> usize {
        self.sizes().0
    }

    #[getter]
    fn near_size(&self) -> usize {
        self.sizes().1
    }

    /// The lidar's maximum range, m: a beam without a return reads it.
    #[getter]
    fn range_max(&self) -> f32 {
        self.env.spec().lidar.range_max
    }

    /// Bounds of the odometry: `(m, rad)` over one step, and m since an episode's start (the
    /// step limit's worth of steps). The odometry noise counts ten standard deviations.
    #[getter]
    fn odometry_bounds(&self) -> (f32, f32, f32) {
        let (cfg, r) = (&self.cfg, self.env.robot());
        let xy = r.v_min.abs().max(r.v_max) * r.dt + 10.0 * cfg.robot.odom_noise_xy * std::f32::consts::SQRT_2;
        let theta = r.omega_max * r.dt + 10.0 * cfg.robot.odom_noise_theta;
        (xy, theta, xy * cfg.episode.max_steps(cfg.world.kind) as f32)
    }

    /// `(v_min, v_max, omega_max)`: m/s, m/s, rad/s.
    #[getter]
    fn limits(&self) -> (f32, f32, f32) {
        let r = self.env.robot();
        (r.v_min, r.v_max, r.omega_max)
    }

    /// The step limit of an episode.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.cfg.episode.max_steps(self.cfg.world.kind)
    }

    #[getter]
    fn backend(&self) -> String {
        self.env.backend_name()
    }

    /// New episodes everywhere, env `i` from seed `seed + i`; the observations (views, valid
    /// until the step after next).
    fn reset<'py>(slf: &Bound<'py, Self>, seed: u64) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let mut this = slf.borrow_mut();
        let this = &mut *this;
        let env = &mut this.env;
        py.detach(|| env.reset(seed).map(|_| ())).map_err(runtime_error)?;
        this.since.fill([0.0; 3]);
        this.env.swap_obs(&mut this.spare);
        let (far, near) = this.sizes();
        obs_dict(py, &this.spare, &this.since, far, near, Some(slf.as_any()))
    }

    /// One step of every env from `actions` `[N, 2]` in `[-1, 1]` (mapped to `(v, ω)` as the
    /// agents map theirs); an env whose `holds` entry is true stays as it is
    /// ([`VecEnv::step_holding`]). Returns `(obs, reward, terminated, truncated, ended,
    /// final_obs, final_info)`: `obs` after autoreset, `ended` the envs whose episode ended,
    /// with their final observations and how the episodes went, row by row.
    #[pyo3(signature = (actions, holds=None))]
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        actions: PyReadonlyArray2<'py, f32>,
        holds: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyDict>, Bound<'py, PyDict>)>
    {
        let py = slf.py();
        let mut this = slf.borrow_mut();
        let this = &mut *this;
        let n = this.env.len();
        if actions.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!("actions must be [{n}, 2], got {:?}", actions.shape())));
        }
        let a = actions.as_slice().map_err(|e| PyValueError::new_err(format!("actions must be contiguous: {e}")))?;
        let holds: Vec<bool> = match holds {
            Some(h) if h.len() == n => h.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?.to_vec(),
            Some(h) => return Err(PyValueError::new_err(format!("holds must be [{n}], got {:?}", h.shape()))),
            None => Vec::new(),
        };
        if a.iter().any(|x| !x.is_finite()) {
            return Err(PyValueError::new_err("actions must be finite"));
        }
        let clipped: Vec<f32> = a.iter().map(|x| x.clamp(-1.0, 1.0)).collect();
        hrlnav::agent::flat::to_actions(&clipped, &this.bounds, &mut this.actions);
        let (env, acts) = (&mut this.env, &this.actions);
        py.detach(|| env.step_holding(acts, &holds).map(|_| ())).map_err(runtime_error)?;
        let (far, near) = this.sizes();
        let out = this.env.last_output();
        let fin: &FinalObservations = out.final_obs;
        let mut final_since = Vec::with_capacity(fin.env.len());
        for (k, &i) in fin.env.iter().enumerate() {
            final_since.push(compose(this.since[i], &fin.obs.odometry[3 * k..3 * k + 3]));
            this.since[i] = [0.0; 3];
        }
        for i in 0..n {
            if out.info[i].is_none() {
                this.since[i] = compose(this.since[i], &out.obs.odometry[3 * i..3 * i + 3]);
            }
        }
        let final_obs = obs_dict(py, &fin.obs, &final_since, far, near, None)?;
        let infos: Vec<&EpisodeInfo> = out.info.iter().flatten().collect();
        let final_info = info_dict(py, &infos)?;
        let reward = Array1::from(out.reward.to_vec()).into_pyarray(py).into_any();
        let terminated = Array1::from(out.terminated.to_vec()).into_pyarray(py).into_any();
        let truncated = Array1::from(out.truncated.to_vec()).into_pyarray(py).into_any();
        let ended = Array1::from_iter(fin.env.iter().map(|&i| i as i64)).into_pyarray(py).into_any();
        this.env.swap_obs(&mut this.spare);
        let obs = obs_dict(py, &this.spare, &this.since, far, near, Some(slf.as_any()))?;
        Ok((obs, reward, terminated, truncated, ended, final_obs, final_info))
    }
}

/// A trained agent of a run folder (`hrlnav train --out`), behind the safety filter its run
/// chose, acting as `hrlnav eval` does.
#[pyclass(unsendable, module = "hrlnav._native")]
pub struct Policy {
    policy: Box<dyn hrlnav::agent::Policy>,
    bounds: ActionBounds,
    /// The simulator `hrlnav eval` runs it in, as TOML (its run's, without the curriculum).
    #[pyo3(get)]
    config: String,
    #[pyo3(get)]
    agent: String,
    /// Envs it follows; 0 before the first `act`.
    envs: usize,
}

/// Host observations from the arrays of [`obs_dict`].
pub(crate) fn observations(obs: &Bound<'_, PyDict>) -> PyResult<Observations> {
    let get = |key: &str| -> PyResult<PyReadonlyArrayDyn<'_, f32>> {
        obs.get_item(key)?
            .with_context(|| format!("observation `{key}` missing"))
            .map_err(value_error)?
            .extract()
            .map_err(|e: PyErr| PyValueError::new_err(format!("observation `{key}` must be a float32 array: {e}")))
    };
    let ranges = get("ranges")?;
    let (n, beams) = match ranges.shape() {
        [n, b] => (*n, *b),
        s => return Err(PyValueError::new_err(format!("observation `ranges` must be [N, beams], got {s:?}"))),
    };
    let hits: PyReadonlyArrayDyn<'_, u8> = obs.get_item("hits")?.context("observation `hits` missing").map_err(value_error)?.extract()?;
    let vec = |a: PyReadonlyArrayDyn<'_, f32>| a.as_array().iter().copied().collect::<Vec<f32>>();
    let (far, near) = (get("far")?, get("near")?);
    // Sizes that do not fit the scan's N rows would index past them in the agents.
    let (velocity, odometry) = (get("velocity")?, get("step_odometry")?);
    for (key, len, per_row) in [("hits", hits.len(), beams), ("velocity", velocity.len(), 2), ("step_odometry", odometry.len(), 3)] {
        if len != n * per_row {
            return Err(PyValueError::new_err(format!("observation `{key}` must hold {per_row} values per row of `ranges` ({n} rows), got {len}")));
        }
    }
    for (key, len) in [("far", far.len()), ("near", near.len())] {
        if n == 0 || len % n != 0 {
            return Err(PyValueError::new_err(format!("observation `{key}` must be [N, 2, S, S] with N = {n}, got {len} floats")));
        }
    }
    let (far_floats, near_floats) = (far.len() / n.max(1), near.len() / n.max(1));
    Ok(Observations {
        n,
        beams,
        far_floats,
        near_floats,
        ranges: vec(ranges),
        hits: hits.as_array().iter().map(|&h| h as u32).collect(),
        far: vec(far),
        near: vec(near),
        velocity: vec(velocity),
        odometry: vec(odometry),
        device: None,
    })
}

#[pymethods]
impl Policy {
    /// The agent of run folder `run` (its config says which).
    #[staticmethod]
    fn load(run: PathBuf) -> PyResult<Self> {
        let folder = RunFolder::open(&run).map_err(value_error)?;
        let kind = folder.cfg.run.agent;
        let policy = folder.policy(kind, &Device::flex(), None).map_err(value_error)?;
        let mut sim = folder.cfg.sim.clone();
        sim.curriculum = Default::default();
        let config = toml::to_string(&sim).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let agent = match kind {
            AgentKind::Flat => "flat",
            AgentKind::Hrl => "hrl",
        };
        Ok(Self { bounds: action_bounds(&hrlnav::sim::robot::RobotParams::from_config(&sim)), policy, config, agent: agent.into(), envs: 0 })
    }

    /// Actions `[N, 2]` in `[-1, 1]` for observations `obs` (a `VectorEnv`'s), where
    /// `episode_start[i]` says that row `i` is the first of an episode (all rows, at the
    /// first call).
    #[pyo3(signature = (obs, episode_start=None))]
    fn act<'py>(&mut self, py: Python<'py>, obs: &Bound<'py, PyDict>, episode_start: Option<PyReadonlyArray1<'py, bool>>) -> PyResult<Bound<'py, PyAny>> {
        let o = observations(obs)?;
        let n = o.n;
        let starts: Vec<bool> = match episode_start {
            Some(s) => s.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?.to_vec(),
            None => vec![self.envs != n; n],
        };
        if starts.len() != n {
            return Err(PyValueError::new_err(format!("episode_start must be [{n}], got {}", starts.len())));
        }
        if self.envs != n {
            self.policy.begin(n);
            self.envs = n;
        } else {
            // What the step since the last call told the simulator's own loop: which episodes
            // ended (the rows starting now), and every other row's motion.
            let ended = EpisodeInfo { success: false, collision: false, timeout: false, steps: 0, return_env: 0.0, path_length: 0.0, shortest_path: None };
            let info: Vec<Option<EpisodeInfo>> = starts.iter().map(|&s| s.then_some(ended)).collect();
            let (zeros, fin) = (vec![false; n], FinalObservations::default());
            let out = StepOutput {
                obs: &o,
                states: &[],
                reward: &vec![0.0; n],
                terminated: &zeros,
                truncated: &zeros,
                collided: &zeros,
                at_target: &zeros,
                arrival: Default::default(),
                info: &info,
                final_obs: &fin,
            };
            self.policy.observe(&out);
        }
        let mut actions = vec![Action::default(); n];
        self.policy.act(&o, &mut actions);
        let physical: Vec<f32> = actions.iter().flat_map(|a| [a.v, a.omega]).collect();
        let mut normalized = vec![0.0; physical.len()];
        self.bounds.to_normalized(&physical, &mut normalized);
        Ok(Array2::from_shape_vec((n, 2), normalized).expect("[N, 2]").into_pyarray(py).into_any())
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add_class::<Policy>()?;
    m.add_class::<latents::Latents>()?;
    Ok(())
}
