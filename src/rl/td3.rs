//! TD3 (Fujimoto, van Hoof, Meger 2018: *Addressing Function Approximation Error in
//! Actor-Critic Methods*) over Burn, for N envs acting in one forward pass.
//!
//! The agent works in a normalised action space `[-1, 1]^act_dim` (the actor ends in `tanh`);
//! [`super::ActionBounds`] maps to and from each dimension's bounds, so exploration and target
//! smoothing noise are fractions of each dimension's half-range, as in Stable-Baselines3.
//!
//! One gradient update ([`Td3::update`]), top to bottom:
//! 1. draw a minibatch and the target smoothing noise on the host, upload them as one tensor;
//! 2. TD target `y = r + γ·(1 − terminated)·min(Q1', Q2')(s', clip(π'(s') + ε, −1, 1))` with
//!    `ε = clip(N(0, σ̃), −c, c)`, on the plain device (no graph);
//! 3. both critics in one forward and one backward pass (`k = 2` [`MlpStack`]), loss = the
//!    sum of their mean squared errors, one Adam step;
//! 4. every `policy_delay` critic updates: actor loss `−mean Q1(s, π(s))` with the critic's
//!    parameters detached (no critic gradients computed), one Adam step, then Polyak
//!    averaging of both target networks.
//!
//! With a [`Recurrent`] front (Fig. 4's recurrent setup), an observation row ends in the GRU's
//! state before it (`[x | h]`, R2D2's stored state), actor and critic see `[x | GRU(x, h)]`,
//! and the GRU learns from the critic's loss through that one step; the TD target uses its
//! current weights (no target copy). With a [`TrainedEncoder`] (Fig. 4's concurrent setup),
//! a row starts with a packed grid that a VAE's encoder, trained the same way, turns into the
//! latent the networks see.
//!
//! The losses stay on the device ([`Td3Losses`]) until a caller reads them, so that an update
//! does not wait for the device; [`super::losses::LossLog`] reads a window's worth back at once.

use anyhow::Result;
use burn::module::Module;
use burn::nn::GruConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::burn_pack::Tensor as PackTensor;
use burn::tensor::{Device, Int, Tensor, TensorData, activation};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use super::checkpoint::{Reader, load_module, load_optim, module_entry, optim_entry};
use super::front::{Front, Recurrent, TrainedEncoder};
use super::losses::Td3Losses;
use super::mlp::MlpStack;
use super::replay::ReplayBuffer;
use crate::vae::EncoderNet;

/// TD3's hyperparameters, what [`Td3::update`] reads (how experience is gathered is
/// [`CollectConfig`](super::collect::CollectConfig)'s). Defaults are Fujimoto et al.'s (the
/// paper's reference code), with Adam's ε from PyTorch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Widths of the hidden layers of the actor and of each critic (ReLU). Default `[256, 256]`.
    pub hidden: Vec<usize>,
    /// Adam learning rate of actor and critics. Default `3e-4`.
    pub learning_rate: f64,
    /// Adam's ε. Default `1e-8` (PyTorch's; Burn's own default is `1e-5`).
    pub adam_epsilon: f32,
    /// Discount factor γ. Default `0.99`.
    pub gamma: f32,
    /// Polyak coefficient τ of the target networks, `θ' ← (1 − τ)·θ' + τ·θ`. Default `0.005`.
    pub tau: f32,
    /// Transitions per gradient update. Default `256`.
    pub batch_size: usize,
    /// Critic updates per actor update and target-network update. Default `2`.
    pub policy_delay: usize,
    /// Std of the target policy smoothing noise, fraction of the half-range. Default `0.2`.
    pub target_noise: f32,
    /// Clip of the target policy smoothing noise, fraction of the half-range. Default `0.5`.
    pub target_noise_clip: f32,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256],
            learning_rate: 3e-4,
            adam_epsilon: 1e-8,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            policy_delay: 2,
            target_noise: 0.2,
            target_noise_clip: 0.5,
        }
    }
}

impl Td3Config {
    /// Checks what serde cannot; errors name the field.
    pub fn validate(&self) -> anyhow::Result<()> {
        let ensure = |ok: bool, msg: &str| if ok { Ok(()) } else { Err(anyhow::anyhow!("{msg}")) };
        ensure(!self.hidden.is_empty() && self.hidden.iter().all(|&h| h > 0), "field `td3.hidden` must list at least one positive width")?;
        ensure(self.learning_rate > 0.0 && self.learning_rate.is_finite(), "field `td3.learning_rate` must be positive")?;
        ensure(self.adam_epsilon > 0.0, "field `td3.adam_epsilon` must be positive")?;
        ensure((0.0..=1.0).contains(&self.gamma), "field `td3.gamma` must be in [0, 1]")?;
        ensure(self.tau > 0.0 && self.tau <= 1.0, "field `td3.tau` must be in (0, 1]")?;
        ensure(self.batch_size > 0, "field `td3.batch_size` must be >= 1")?;
        ensure(self.policy_delay > 0, "field `td3.policy_delay` must be >= 1")?;
        ensure(self.target_noise >= 0.0, "field `td3.target_noise` must be >= 0")?;
        ensure(self.target_noise_clip >= 0.0, "field `td3.target_noise_clip` must be >= 0")
    }
}

/// The four networks, as one module so that one burn-store pack holds them all.
#[derive(Module, Debug)]
pub struct Td3Nets {
    /// Policy π, `k = 1`, on the autodiff device.
    pub actor: MlpStack,
    /// Twin critic `Q1, Q2`, `k = 2`, on the autodiff device.
    pub critic: MlpStack,
    /// Target policy π', plain device.
    pub actor_target: MlpStack,
    /// Target critics, plain device.
    pub critic_target: MlpStack,
}

pub struct Td3 {
    cfg: Td3Config,
    obs_dim: usize,
    act_dim: usize,
    /// The plain device; gradients are taken on `device.autodiff()`.
    device: Device,
    nets: Td3Nets,
    actor_optim: ModuleOptimizer,
    critic_optim: ModuleOptimizer,
    /// Gradient (critic) updates done so far; the actor updates when this is a multiple of
    /// `policy_delay`.
    updates: u64,
    /// Draws minibatch indices and target smoothing noise.
    rng: Pcg64Mcg,
    /// Host staging buffer of one minibatch, `[batch, row_width + act_dim]`, reused.
    staging: Vec<f32>,
    /// A copy of the replay's rows on the learner's device, when it is not the host
    /// ([`Td3::keep_replay_on_device`]).
    device_replay: Option<DeviceReplay>,
    /// What stands between the observation and both networks ([`Td3::with_recurrent`],
    /// [`Td3::with_trained_encoder`]).
    front: Front,
}

/// The rows of a [`ReplayBuffer`] on the learner's device, `[capacity, row_width]`, brought up
/// to date before each update with the rows written since (one or two uploads per sync, as
/// the ring wraps), so that a minibatch is gathered there and only its indices and smoothing
/// noise are uploaded.
#[derive(Debug, Clone, Default)]
pub struct DeviceReplay {
    /// Allocated at the first sync, shaped after the replay.
    rows: Option<Tensor<2>>,
    /// The replay's `written` count at the last sync.
    synced: u64,
}

impl DeviceReplay {
    /// The mirrored rows, up to date with `replay`.
    fn sync(&mut self, replay: &ReplayBuffer, device: &Device) -> Tensor<2> {
        let (cap, width) = (replay.capacity(), replay.row_width());
        let mut rows = self.rows.take().unwrap_or_else(|| Tensor::<2>::zeros([cap, width], device));
        let new = (replay.written() - self.synced).min(cap as u64) as usize;
        let head = replay.head();
        // The new rows end at `head` (exclusive), possibly wrapping past the ring's end.
        let start = (head + cap - new) % cap;
        let ranges: [std::ops::Range<usize>; 2] = if new == 0 {
            [0..0, 0..0]
        } else if start < head {
            [start..head, 0..0]
        } else {
            [start..cap, 0..head]
        };
        for range in ranges.into_iter().filter(|r| !r.is_empty()) {
            let mut data = vec![0.0; range.len() * width];
            for (k, i) in range.clone().enumerate() {
                replay.write_row(i, &mut data[k * width..(k + 1) * width]);
            }
            let values = Tensor::<2>::from_data(TensorData::new(data, [range.len(), width]), device);
            rows = rows.slice_assign([range, 0..width], values);
        }
        self.synced = replay.written();
        self.rows = Some(rows.clone());
        rows
    }
}

impl Td3 {
    /// Networks initialised from `seed`, on `device` (a plain device such as `Device::flex()`).
    /// Also turns on [`super::flush_subnormals`].
    pub fn new(cfg: Td3Config, obs_dim: usize, act_dim: usize, device: &Device, seed: u64) -> Self {
        Self::seeing(cfg, obs_dim, obs_dim, act_dim, device, seed)
    }

    /// [`Td3::new`] for rows of `obs_dim` floats that a front turns into `seen_dim` before
    /// the networks ([`Td3::with_trained_encoder`]).
    pub fn seeing(cfg: Td3Config, obs_dim: usize, seen_dim: usize, act_dim: usize, device: &Device, seed: u64) -> Self {
        super::flush_subnormals();
        let device = device.clone().inner();
        let ad = device.clone().autodiff();
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let sizes = |input: usize, output: usize| [&[input][..], &cfg.hidden, &[output]].concat();
        let actor = MlpStack::new(1, &sizes(seen_dim, act_dim), &mut rng, &ad);
        let critic = MlpStack::new(2, &sizes(seen_dim + act_dim, 1), &mut rng, &ad);
        let nets = Td3Nets { actor_target: actor.valid(), critic_target: critic.valid(), actor, critic };
        let adam = AdamConfig::new().with_epsilon(cfg.adam_epsilon);
        Self {
            obs_dim,
            act_dim,
            device,
            nets,
            actor_optim: adam.init(),
            critic_optim: adam.init(),
            updates: 0,
            rng,
            staging: Vec::new(),
            device_replay: None,
            front: Front::Observation,
            cfg,
        }
    }

    /// This learner with a GRU of `hidden` units: its observation rows end in the state
    /// before the step, `obs_dim − hidden` floats before it ([`Recurrent`]). Initialised from
    /// `seed`, like the networks; replaces any other front.
    pub fn with_recurrent(mut self, hidden: usize, seed: u64) -> Self {
        assert!(hidden > 0 && hidden < self.obs_dim, "a GRU state of {hidden} in rows of {}", self.obs_dim);
        let ad = self.device.clone().autodiff();
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let gru = crate::vae::seeded(GruConfig::new(self.obs_dim - hidden, hidden, true).init(&ad), &mut rng);
        let optim = AdamConfig::new().with_epsilon(self.cfg.adam_epsilon).init();
        self.front = Front::Recurrent(Box::new(Recurrent { gru, optim, hidden }));
        self
    }

    /// This learner with `net` (on the autodiff device) encoding the first `packed` floats of
    /// each row, a packed grid ([`TrainedEncoder`]); built [`Td3::seeing`] the encoding's width.
    /// Replaces any other front.
    pub fn with_trained_encoder(mut self, net: EncoderNet, packed: usize) -> Self {
        let seen = self.nets.actor.layers[0].weight.dims()[1];
        assert_eq!(seen, self.obs_dim - packed + net.latent(), "the networks see the encoding in the packed grid's place");
        let optim = AdamConfig::new().with_epsilon(self.cfg.adam_epsilon).init();
        self.front = Front::TrainedEncoder(Box::new(TrainedEncoder { net, optim, packed }));
        self
    }

    /// [`Front::seen`] on the plain device.
    fn seen(&self, obs: Tensor<2>) -> Tensor<2> {
        self.front.seen(obs, false)
    }

    pub fn config(&self) -> &Td3Config {
        &self.cfg
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Gradient updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The stream of minibatches and target smoothing noise, as a checkpoint keeps it.
    pub fn rng(&self) -> &Pcg64Mcg {
        &self.rng
    }

    /// The deterministic policy for N envs in one forward pass: `obs` `[N, obs_dim]` →
    /// `actions` `[N, act_dim]` in `[-1, 1]`.
    pub fn act(&self, obs: &[f32], actions: &mut [f32]) {
        self.act_with_state(obs, actions);
    }

    /// [`Td3::act`], and with a GRU its state after each row `[N, hidden]` (the state the
    /// next observation carries, from the same forward pass); `None` without one.
    pub fn act_with_state(&self, obs: &[f32], actions: &mut [f32]) -> Option<Vec<f32>> {
        let n = obs.len() / self.obs_dim;
        let x = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [n, self.obs_dim]), &self.device);
        let seen = self.seen(x);
        let y = policy(&self.nets.actor.valid(), seen.clone().unsqueeze::<3>()).into_data();
        actions.copy_from_slice(y.as_slice::<f32>().expect("f32 actions"));
        let hidden = self.front.recurrent_hidden()?;
        let state = seen.narrow(1, self.obs_dim - hidden, hidden);
        Some(state.into_data().try_to_vec::<f32>().expect("f32 states"))
    }

    /// Both critics' values for N pairs: `obs` `[N, obs_dim]`, `actions` `[N, act_dim]` in
    /// `[-1, 1]` → `[2, N]` (`Q1` row, then `Q2`).
    pub fn critic_values(&self, obs: &[f32], actions: &[f32]) -> Vec<f32> {
        let n = obs.len() / self.obs_dim;
        let x = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [n, self.obs_dim]), &self.device);
        let a = Tensor::<2>::from_data(TensorData::new(actions.to_vec(), [n, self.act_dim]), &self.device);
        let q = self.nets.critic.valid().forward(Tensor::cat(vec![self.seen(x), a], 1).unsqueeze());
        q.into_data().try_to_vec::<f32>().expect("f32 values")
    }

    /// Every parameter of the actor, the critics and both targets, copied to the host.
    pub fn parameters(&self) -> Vec<f32> {
        let n = &self.nets;
        [&n.actor, &n.critic, &n.actor_target, &n.critic_target].iter().flat_map(|m| m.values()).collect()
    }

    /// From now on, the replay this learner updates from is mirrored on its device
    /// ([`DeviceReplay`]); for a device other than the host (on `flex` it only copies). The
    /// minibatches are the same: the same indices and noise from the same stream.
    pub fn keep_replay_on_device(&mut self) {
        self.device_replay = Some(DeviceReplay::default());
    }

    /// Everything a checkpoint keeps of this learner but its update count and stream (the
    /// trainer's JSON state holds those, [`Self::updates`], [`Self::rng`]): the entries
    /// `{prefix}nets` (actor, twin critic and both targets), `{prefix}actor_optim`,
    /// `{prefix}critic_optim`, and a front's `{prefix}gru`, `{prefix}gru_optim` or
    /// `{prefix}encoder`, `{prefix}encoder_optim`. A prefix tells several learners in one
    /// file apart.
    pub fn entries(&self, prefix: &str) -> Result<Vec<PackTensor>> {
        let mut entries = vec![
            module_entry(&format!("{prefix}nets"), &self.nets, "the networks")?,
            optim_entry(&format!("{prefix}actor_optim"), &self.actor_optim, "the actor's Adam state")?,
            optim_entry(&format!("{prefix}critic_optim"), &self.critic_optim, "the critics' Adam state")?,
        ];
        entries.extend(self.front.entries(prefix, true)?);
        Ok(entries)
    }

    /// What a policy file keeps of [`Self::entries`]: the networks and the front's weights,
    /// without Adam states ([`Self::restore_nets`] reads them).
    pub fn policy_entries(&self, prefix: &str) -> Result<Vec<PackTensor>> {
        let mut entries = vec![module_entry(&format!("{prefix}nets"), &self.nets, "the networks")?];
        entries.extend(self.front.entries(prefix, false)?);
        Ok(entries)
    }

    /// Restores the networks and the front's weights alone ([`Self::policy_entries`]); this
    /// learner was built with the config that saved them.
    pub fn restore_nets(&mut self, reader: &Reader, prefix: &str) -> Result<()> {
        load_module(reader, &format!("{prefix}nets"), &mut self.nets, "the configured networks")?;
        self.front.restore_weights(reader, prefix)
    }

    /// Restores what [`Self::entries`] saved, with the update count and stream the trainer's
    /// state kept; this learner was built with the config that saved them.
    pub fn restore(&mut self, reader: &Reader, prefix: &str, updates: u64, rng: Pcg64Mcg) -> Result<()> {
        self.restore_nets(reader, prefix)?;
        load_optim(reader, &format!("{prefix}actor_optim"), &mut self.actor_optim)?;
        load_optim(reader, &format!("{prefix}critic_optim"), &mut self.critic_optim)?;
        self.front.restore_optim(reader, prefix)?;
        self.updates = updates;
        self.rng = rng;
        Ok(())
    }

    /// One TD3 gradient update on a minibatch drawn uniformly from `replay`; its losses stay
    /// on the device.
    pub fn update(&mut self, replay: &ReplayBuffer) -> Td3Losses {
        let (o, a, b) = (self.obs_dim, self.act_dim, self.cfg.batch_size);
        let row = replay.row_width();
        let width = row + a;

        // 1. Minibatch rows [obs | action | reward | next_obs | not_terminated | noise]: one
        // upload, or on the device a gather of the mirrored rows and an upload of the indices
        // and the noise.
        let (sigma, clip) = (self.cfg.target_noise, self.cfg.target_noise_clip);
        let noise = |rng: &mut Pcg64Mcg, out: &mut [f32]| {
            for e in out {
                let z: f32 = StandardNormal.sample(rng);
                *e = (sigma * z).clamp(-clip, clip);
            }
        };
        let batch = match &mut self.device_replay {
            None => {
                self.staging.resize(b * width, 0.0);
                for r in self.staging.chunks_exact_mut(width) {
                    replay.write_row(replay.sample_index(&mut self.rng), &mut r[..row]);
                    noise(&mut self.rng, &mut r[row..]);
                }
                Tensor::<2>::from_data(TensorData::new(self.staging.clone(), [b, width]), &self.device)
            }
            Some(mirror) => {
                let rows = mirror.sync(replay, &self.device);
                let (mut index, mut eps) = (Vec::with_capacity(b), vec![0.0; b * a]);
                for e in eps.chunks_exact_mut(a) {
                    index.push(replay.sample_index(&mut self.rng) as i64);
                    noise(&mut self.rng, e);
                }
                let index = Tensor::<1, Int>::from_data(TensorData::new(index, [b]), &self.device);
                let eps = Tensor::<2>::from_data(TensorData::new(eps, [b, a]), &self.device);
                Tensor::cat(vec![rows.select(0, index), eps], 1)
            }
        };
        let col = |start: usize, len: usize| batch.clone().narrow(1, start, len);
        let (obs, action, reward) = (col(0, o), col(o, a), col(o + a, 1));
        let (next_obs, not_terminated, noise) = (col(o + a + 1, o), col(2 * o + a + 1, 1), col(row, a));

        // 2. TD target on the plain device: [B, 1].
        let next_obs = self.seen(next_obs);
        let next_action = (policy(&self.nets.actor_target, next_obs.clone().unsqueeze()) + noise.unsqueeze()).clamp(-1.0, 1.0);
        let next_q = self.nets.critic_target.forward(Tensor::cat(vec![next_obs.unsqueeze(), next_action], 2));
        let next_q = next_q.min_dim(0).reshape([b, 1]);
        let target = reward + not_terminated * next_q.mul_scalar(self.cfg.gamma);

        // 3. Both critics: one forward [2, B, 1], one backward, one Adam step (and one of the
        // GRU or the encoder, which the critics' loss reaches through what they see).
        let obs = self.front.seen(Tensor::from_inner(obs), true);
        let q = self.nets.critic.forward(Tensor::cat(vec![obs.clone().unsqueeze::<3>(), Tensor::from_inner(action).unsqueeze()], 2));
        let critic_loss = (q - Tensor::from_inner(target).unsqueeze::<3>()).square().sum().div_scalar(b as f32);
        let mut losses = Td3Losses { critic: critic_loss.clone().inner(), actor: None };
        let lr = self.cfg.learning_rate;
        let mut all = critic_loss.backward();
        let grads = GradientsParams::from_module(&mut all, &self.nets.critic);
        self.nets.critic = self.critic_optim.step(lr, self.nets.critic.clone(), grads);
        self.front.step(lr, &mut all);
        self.updates += 1;
        // The actor sees the front's output as a given.
        let obs = if self.front.learns() { obs.detach() } else { obs }.unsqueeze::<3>();

        // 4. Delayed policy update and Polyak averaging of the targets.
        if self.updates.is_multiple_of(self.cfg.policy_delay as u64) {
            let pi = policy(&self.nets.actor, obs.clone());
            let actor_loss = self.nets.critic.forward_first_detached(Tensor::cat(vec![obs, pi], 2)).mean().neg();
            losses.actor = Some(actor_loss.clone().inner());
            let grads = GradientsParams::from_grads(actor_loss.backward(), &self.nets.actor);
            self.nets.actor = self.actor_optim.step(lr, self.nets.actor.clone(), grads);
            let tau = self.cfg.tau;
            self.nets.actor_target.soft_update(&self.nets.actor, tau);
            self.nets.critic_target.soft_update(&self.nets.critic, tau);
        }
        losses
    }
}

/// `tanh` of the actor MLP: `obs` `[1, B, obs_dim]` → actions `[1, B, act_dim]` in `[-1, 1]`.
fn policy(actor: &MlpStack, obs: Tensor<3>) -> Tensor<3> {
    activation::tanh(actor.forward(obs))
}
