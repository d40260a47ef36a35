//! [`Front`]: what stands between a [`super::td3::Td3`]'s observation rows and its actor and
//! critics. Nothing (the rows are what the networks see), a GRU whose state rides at the end of
//! each row (Fig. 4's recurrent setup, R2D2's stored state), or a VAE's encoder over a packed
//! grid at the start of each row (Fig. 4's concurrent setup). A front with weights learns from
//! the critics' loss, with its own Adam, and saves itself beside the networks.

use anyhow::Result;
use burn::module::Module;
use burn::nn::Gru;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::store::burn_pack::Tensor as PackTensor;
use burn::tensor::{Gradients, Tensor};

use super::checkpoint::{Reader, load_module, load_optim, module_entry, optim_entry};
use crate::vae::EncoderNet;
use crate::vae::packed::unpack_grids;

pub enum Front {
    /// The rows themselves.
    Observation,
    Recurrent(Box<Recurrent>),
    TrainedEncoder(Box<TrainedEncoder>),
}

/// A GRU of `hidden` units over the first `obs_dim − hidden` floats of an observation row,
/// from the state in its last `hidden`; on the autodiff device.
pub struct Recurrent {
    pub(super) gru: Gru,
    pub(super) optim: ModuleOptimizer,
    pub hidden: usize,
}

/// A grid encoder over the first `packed` floats of an observation row (a packed grid,
/// [`crate::agent::features::pack_grid`]), on the autodiff device.
pub struct TrainedEncoder {
    pub(super) net: EncoderNet,
    pub(super) optim: ModuleOptimizer,
    pub packed: usize,
}

impl Recurrent {
    /// `[B, obs_dim]` rows `[x | h]` → `[x | GRU(x, h)]`.
    fn features(gru: &Gru, hidden: usize, obs: Tensor<2>) -> Tensor<2> {
        let d = obs.dims()[1];
        let x = obs.clone().narrow(1, 0, d - hidden);
        let h = obs.narrow(1, d - hidden, hidden);
        let next = gru.forward(x.clone().unsqueeze_dim::<3>(1), Some(h)).squeeze_dim::<2>(1);
        Tensor::cat(vec![x, next], 1)
    }
}

impl TrainedEncoder {
    /// `[B, obs_dim]` rows `[packed grid | rest]` → `[μ | rest]`.
    fn features(net: &EncoderNet, packed: usize, obs: Tensor<2>) -> Tensor<2> {
        let d = obs.dims()[1];
        let latent = net.forward(unpack_grids(obs.clone().narrow(1, 0, packed), net.size));
        match d - packed {
            0 => latent,
            rest => Tensor::cat(vec![latent, obs.narrow(1, packed, rest)], 1),
        }
    }
}

impl Front {
    /// `[N, obs_dim]` rows → what actor and critic see: the rows themselves, or with a GRU
    /// `[x | GRU(x, h)]`, or with an encoder `[μ | rest]`; through the front's autodiff weights
    /// where `online` (the critics' loss reaches them), their plain copy otherwise.
    pub(super) fn seen(&self, obs: Tensor<2>, online: bool) -> Tensor<2> {
        match self {
            Self::Observation => obs,
            Self::Recurrent(r) => Recurrent::features(&if online { r.gru.clone() } else { r.gru.valid() }, r.hidden, obs),
            Self::TrainedEncoder(e) => TrainedEncoder::features(&if online { e.net.clone() } else { e.net.valid() }, e.packed, obs),
        }
    }

    /// Whether it has weights of its own, which only the critics' loss trains.
    pub(super) fn learns(&self) -> bool {
        !matches!(self, Self::Observation)
    }

    /// The GRU's units, with one.
    pub(super) fn recurrent_hidden(&self) -> Option<usize> {
        match self {
            Self::Recurrent(r) => Some(r.hidden),
            _ => None,
        }
    }

    /// One Adam step of its weights on their share of the critics' gradients `grads`.
    pub(super) fn step(&mut self, lr: f64, grads: &mut Gradients) {
        match self {
            Self::Observation => {}
            Self::Recurrent(r) => {
                let g = GradientsParams::from_module(grads, &r.gru);
                r.gru = r.optim.step(lr, r.gru.clone(), g);
            }
            Self::TrainedEncoder(e) => {
                let g = GradientsParams::from_module(grads, &e.net);
                e.net = e.optim.step(lr, e.net.clone(), g);
            }
        }
    }

    /// Its weights' entry `{prefix}gru` or `{prefix}encoder`, and with `optim` its Adam
    /// state's after it (`…_optim`).
    pub(super) fn entries(&self, prefix: &str, optim: bool) -> Result<Vec<PackTensor>> {
        let (weights, adam) = match self {
            Self::Observation => return Ok(Vec::new()),
            Self::Recurrent(r) => (module_entry(&format!("{prefix}gru"), &r.gru, "the GRU")?, (&r.optim, "gru_optim", "the GRU's Adam state")),
            Self::TrainedEncoder(e) => {
                (module_entry(&format!("{prefix}encoder"), &e.net, "the trained encoder")?, (&e.optim, "encoder_optim", "the encoder's Adam state"))
            }
        };
        let mut entries = vec![weights];
        if optim {
            let (o, name, what) = adam;
            entries.push(optim_entry(&format!("{prefix}{name}"), o, what)?);
        }
        Ok(entries)
    }

    /// Restores the weights [`Self::entries`] saved into this front (built with the same
    /// config).
    pub(super) fn restore_weights(&mut self, reader: &Reader, prefix: &str) -> Result<()> {
        match self {
            Self::Observation => Ok(()),
            Self::Recurrent(r) => load_module(reader, &format!("{prefix}gru"), &mut r.gru, "the configured GRU"),
            Self::TrainedEncoder(e) => load_module(reader, &format!("{prefix}encoder"), &mut e.net, "the configured encoder"),
        }
    }

    /// Restores the Adam state [`Self::entries`] saved.
    pub(super) fn restore_optim(&mut self, reader: &Reader, prefix: &str) -> Result<()> {
        match self {
            Self::Observation => Ok(()),
            Self::Recurrent(r) => load_optim(reader, &format!("{prefix}gru_optim"), &mut r.optim),
            Self::TrainedEncoder(e) => load_optim(reader, &format!("{prefix}encoder_optim"), &mut e.optim),
        }
    }
}
