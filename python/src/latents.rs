//! [`Latents`]: the paper's features of a [`Sim`]'s observations, for Python algorithms that
//! should start where the paper's agents start rather than from the raw grids. A row is the
//! flat agent's observation ([`FlatObserver`], the paper's design: no lidar sectors)
//! `[μ_far (z) | v_measured / v_max | ω_measured / ω_max | v_cmd / v_max | ω_cmd / ω_max]`,
//! followed, when asked, by the near grid's `μ_near` (the middle layer's view). The frozen
//! encoders are the shipped ones or a run folder's (`encoder.bpk`, `encoder-near.bpk`), and
//! encode on the CPU with [`hrlnav::vae::GridEncoder`]'s fast path, as `hrlnav train` does on
//! the CPU backend.

use std::path::PathBuf;

use burn::tensor::Device;
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use hrlnav::agent::flat::FlatObserver;
use hrlnav::run::RunFolder;
use hrlnav::vae::{GridEncoder, GridKind, TrainedVae};

use crate::{Sim, observations, value_error};

#[pyclass(unsendable, module = "hrlnav._native")]
pub struct Latents {
    far: GridEncoder,
    near: Option<GridEncoder>,
    observer: FlatObserver,
    /// Where the encoders come from: `"shipped"` or the run folder.
    #[pyo3(get)]
    source: String,
}

/// The encoder of `kind` from `run` (or the shipped one), checked to read the grids of `size`.
fn encoder(run: Option<&RunFolder>, kind: GridKind, size: usize, device: &Device) -> anyhow::Result<GridEncoder> {
    let trained = match run {
        Some(folder) => TrainedVae::from_bytes(&folder.encoder(kind, device)?, device, &folder.dir.display().to_string())?,
        None => TrainedVae::shipped(kind, device)?,
    };
    anyhow::ensure!(trained.config.size == size, "the {} encoder reads {1}×{1} grids, the simulator makes {2}×{2}", kind.name(), trained.config.size, size);
    Ok(GridEncoder::new(trained, device))
}

#[pymethods]
impl Latents {
    /// The features of `sim`'s observations: the far latent, velocities and last action, and
    /// with `near` the near latent after them; encoders from the run folder `run` (None: the
    /// shipped ones).
    #[new]
    #[pyo3(signature = (sim, near=false, run=None))]
    fn new(sim: &Sim, near: bool, run: Option<PathBuf>) -> PyResult<Self> {
        let device = Device::flex();
        let folder = run.as_deref().map(RunFolder::open).transpose().map_err(value_error)?;
        let (far_size, near_size) = sim.sizes();
        let far = encoder(folder.as_ref(), GridKind::Far, far_size, &device).map_err(value_error)?;
        let near = near.then(|| encoder(folder.as_ref(), GridKind::Near, near_size, &device)).transpose().map_err(value_error)?;
        let observer = FlatObserver { robot: sim.env.robot().clone(), lidar_sectors: 0, lidar_range: 0.0 };
        let source = run.map_or("shipped".to_string(), |r| r.display().to_string());
        Ok(Self { far, near, observer, source })
    }

    /// Floats per row.
    #[getter]
    fn dim(&self) -> usize {
        self.observer.dim(self.far.latent()) + self.near.as_ref().map_or(0, GridEncoder::latent)
    }

    /// `(z_far, z_near)`: the latents' sizes (0 without the near one).
    #[getter]
    fn latent_sizes(&self) -> (usize, usize) {
        (self.far.latent(), self.near.as_ref().map_or(0, GridEncoder::latent))
    }

    /// The features `[N, dim]` (float32) of the observations `obs` (a `Sim`'s arrays).
    fn observe<'py>(&self, py: Python<'py>, obs: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
        let o = observations(obs)?;
        let sizes = [("far", &o.far, Some(&self.far)), ("near", &o.near, self.near.as_ref())];
        for (key, grids, enc) in sizes {
            let Some(enc) = enc else { continue };
            let s = enc.config.size;
            if grids.len() != o.n * 2 * s * s {
                return Err(PyValueError::new_err(format!("observation `{key}` must be [N, 2, {s}, {s}] with N = {}, got {} floats", o.n, grids.len())));
            }
        }
        let mut flat = Vec::new();
        self.observer.observe(&self.far.encode(&o.far), &o, &mut flat);
        let Some(near) = &self.near else {
            return Ok(Array2::from_shape_vec((o.n, flat.len() / o.n.max(1)), flat).expect("[N, dim]").into_pyarray(py).into_any());
        };
        let near_latents = near.encode(&o.near);
        let (a, b) = (flat.len() / o.n.max(1), near.latent());
        let mut rows = Vec::with_capacity(o.n * (a + b));
        for i in 0..o.n {
            rows.extend_from_slice(&flat[i * a..(i + 1) * a]);
            rows.extend_from_slice(&near_latents[i * b..(i + 1) * b]);
        }
        Ok(Array2::from_shape_vec((o.n, a + b), rows).expect("[N, dim]").into_pyarray(py).into_any())
    }
}
