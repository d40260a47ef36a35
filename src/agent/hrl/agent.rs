//! [`HrlAgent`]: the hierarchy's networks (a TD3 learner per layer, the two frozen grid
//! encoders, `p3`) and the layers' observations of a batch of envs.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use burn::tensor::Device;
use rayon::prelude::*;

use super::p3::P3;
use super::settings::HrlSettings;
use super::state::EnvLayers;
use super::{ACT, Layer};
use crate::agent::features::{EnvMemory, Feature, ObsLayout, Row};
use crate::agent::flat::action_bounds;
use crate::agent::frontier::FrontierMapper;
use crate::agent::shield::Shield;
use crate::rl::ActionBounds;
use crate::rl::seeds;
use crate::rl::td3::{Td3, Td3Config};
use crate::sim::robot::RobotParams;
use crate::sim::sensor::Observations;
use crate::vae::GridEncoder;

/// The three TD3 learners, the two frozen encoders and `p3`.
pub struct HrlAgent {
    pub settings: HrlSettings,
    /// The layers' observations, indexed by [`Layer`] ([`HrlSettings::layouts`]): the learners'
    /// input widths.
    pub observations: [ObsLayout; 3],
    pub far: GridEncoder,
    pub near: GridEncoder,
    /// The layers' learners, indexed by [`Layer`].
    pub td3: [Td3; 3],
    pub p3: P3,
    pub robot: RobotParams,
    /// L1's safety filter, when `settings.shield_margin` asks for one ([`Self::with_shield`]).
    pub shield: Option<Shield>,
    /// The mapper of L3's frontier cue, when `settings.l3.observation.frontier` asks for one
    /// ([`Self::with_frontier`]); each env's map is in its [`EnvMemory`].
    pub(super) frontier: Option<FrontierMapper>,
    pub(super) bounds: ActionBounds,
    /// Nanoseconds spent writing L3's rows after the encoder (its features on the host: the
    /// frontier map and path above all) since [`Self::take_l3_features_s`] last asked.
    l3_features_ns: AtomicU64,
}

impl HrlAgent {
    /// Fresh learners on `device`, seeded from `seed` (one stream per layer, and for `p3` and
    /// L3's GRU).
    pub fn new(settings: HrlSettings, td3: &Td3Config, far: GridEncoder, near: GridEncoder, robot: RobotParams, device: &Device, seed: u64) -> Self {
        let observations = settings.layouts(far.latent(), near.latent(), far.config.size);
        let layer_seed = |k: u64| seeds::stream(seed, k);
        let learner = |layer: Layer| {
            Td3::new(settings.learners()[layer].td3(td3), observations[layer].dim(), ACT[layer.index()], device, layer_seed(layer.index() as u64 + 1))
        };
        let l3_dim = observations[Layer::L3].dim();
        let top = &settings.l3;
        let l3 = match (top.recurrent, top.train_encoder) {
            (0, false) => learner(Layer::L3),
            (h, false) => learner(Layer::L3).with_recurrent(h, layer_seed(5)),
            (_, true) => {
                let packed = observations[Layer::L3].features[0].size();
                let net = far.trainable(&device.clone().inner().autodiff()).expect("a loaded VAE packs and loads again");
                Td3::seeing(top.learner.td3(td3), l3_dim, l3_dim - packed + far.latent(), ACT[Layer::L3.index()], device, layer_seed(3))
                    .with_trained_encoder(net, packed)
            }
        };
        Self {
            td3: [learner(Layer::L1), learner(Layer::L2), l3],
            p3: P3::new(settings.p3.clone(), far.latent(), near.latent(), device, layer_seed(4)),
            bounds: action_bounds(&robot),
            observations,
            settings,
            far,
            near,
            robot,
            shield: None,
            frontier: None,
            l3_features_ns: AtomicU64::new(0),
        }
    }

    /// Seconds spent writing L3's features on the host since the last call.
    pub fn take_l3_features_s(&self) -> f64 {
        self.l3_features_ns.swap(0, Ordering::Relaxed) as f64 * 1e-9
    }

    /// This agent with the mapper that L3's frontier cue needs (`l3.observation.frontier`).
    pub fn with_frontier(mut self, mapper: Option<FrontierMapper>) -> Self {
        self.frontier = mapper;
        self
    }

    /// This agent with the safety filter its settings ask for ([`Shield::for_sim`]).
    pub fn with_shield(mut self, shield: Option<Shield>) -> Self {
        self.shield = shield;
        self
    }

    /// Its layers' observations against a lidar of `beams` beams (a sector needs a beam).
    pub fn validate_sensor(&self, beams: usize) -> anyhow::Result<()> {
        self.observations.iter().chain([&self.p3.layout]).try_for_each(|o| o.validate_sensor(beams))
    }

    /// Floats of L2's sensing: its observation without `prog2`.
    pub fn l2_sensing_dim(&self) -> usize {
        self.observations[Layer::L2].sensing_dim()
    }

    /// L2's sensing `[R, l2_sensing_dim]` of rows `rows` of `obs`: each row's near latent (the
    /// rows encoded together), then its lidar sectors.
    pub fn l2_sensing(&self, obs: &Observations, rows: &[usize]) -> Vec<f32> {
        let z = self.near.latent();
        let latents = self.near.encode_rows(obs, rows);
        let mut out = Vec::with_capacity(rows.len() * self.l2_sensing_dim());
        for (k, &i) in rows.iter().enumerate() {
            let scan = i * obs.beams..(i + 1) * obs.beams;
            let latent = &latents[k * z..(k + 1) * z];
            self.observations[Layer::L2].write(&mut Row { latent, ranges: &obs.ranges[scan.clone()], hits: &obs.hits[scan], ..Row::default() }, &mut out);
        }
        out
    }

    /// L3's observation `[R, observations[L3].dim()]` of rows `rows` of `obs`, `layers [N]` and
    /// `memory [N]`; its first `z_far` floats are the far latent, which `p3` sees. A row whose
    /// episode has issued no goal yet starts its memory afresh; with the frontier cue, each
    /// row's scan joins its map.
    pub fn l3_obs(&self, obs: &Observations, layers: &[EnvLayers], memory: &mut [EnvMemory], rows: &[usize]) -> Vec<f32> {
        let z = self.far.latent();
        let layout = &self.observations[Layer::L3];
        let sees_grid = matches!(layout.features[0], Feature::FarGrid { .. });
        let (latents, grids) = match sees_grid {
            false => (self.far.encode_rows(obs, rows), Vec::new()),
            true => (vec![0.0; rows.len() * z], obs.far_rows(rows)),
        };
        let g = grids.len() / rows.len().max(1);
        let mapper = self.frontier.as_ref();
        let t_features = Instant::now();
        // Each row's memory is its own, so the rows are built side by side (the frontier
        // path is the costly part); the floats are those of one row at a time.
        let mut slots: Vec<Option<&mut EnvMemory>> = memory.iter_mut().map(Some).collect();
        let mut own: Vec<(usize, &mut EnvMemory)> = rows.iter().map(|&i| (i, slots[i].take().expect("distinct rows"))).collect();
        let parts: Vec<Vec<f32>> = own
            .par_iter_mut()
            .enumerate()
            .map(|(k, (i, memory))| {
                let i = *i;
                if layers[i].goals_issued == 0 {
                    memory.reset();
                }
                let scan = i * obs.beams..(i + 1) * obs.beams;
                let mut row = Row {
                    latent: &latents[k * z..(k + 1) * z],
                    grid: &grids[k * g..(k + 1) * g],
                    ranges: &obs.ranges[scan.clone()],
                    hits: &obs.hits[scan],
                    episode_motion: layers[i].episode_motion,
                    memory: Some(memory),
                    mapper,
                    ..Row::default()
                };
                let mut out = Vec::with_capacity(layout.dim());
                layout.write(&mut row, &mut out);
                out
            })
            .collect();
        self.l3_features_ns.fetch_add(t_features.elapsed().as_nanos() as u64, Ordering::Relaxed);
        parts.concat()
    }
}
