//! [`MlpStack`]: `k` independent MLPs of the same shape evaluated as one, each layer a
//! single batched matmul over weights `[k, in, out]`. TD3's twin critic is `k = 2` (both
//! critics in one forward and one backward pass), its actor `k = 1`.

use burn::module::{Module, Param, ParamId};
use burn::tensor::{Device, Tensor, TensorData, activation};
use rand::Rng;
use rand_pcg::Pcg64Mcg;

/// One layer of `k` stacked affine maps.
#[derive(Module, Debug)]
pub struct StackedLinear {
    /// `[k, in, out]`
    pub weight: Param<Tensor<3>>,
    /// `[k, 1, out]`
    pub bias: Param<Tensor<3>>,
}

/// `k` MLPs `in → hidden… → out` with ReLU between layers and no activation after the last.
#[derive(Module, Debug)]
pub struct MlpStack {
    pub layers: Vec<StackedLinear>,
}

impl MlpStack {
    /// Weights and biases drawn from `U(-1/√in, 1/√in)` (PyTorch's `nn.Linear` default) with
    /// `rng`, so that a seed fixes the initial parameters on every backend.
    pub fn new(k: usize, sizes: &[usize], rng: &mut Pcg64Mcg, device: &Device) -> Self {
        let layers = sizes
            .windows(2)
            .map(|w| {
                let (fan_in, fan_out) = (w[0], w[1]);
                let bound = 1.0 / (fan_in as f32).sqrt();
                let mut uniform = |shape: [usize; 3]| {
                    let values: Vec<f32> = (0..shape.iter().product()).map(|_| rng.random_range(-bound..bound)).collect();
                    Tensor::<3>::from_data(TensorData::new(values, shape), device)
                };
                StackedLinear {
                    weight: Param::initialized(ParamId::new(), uniform([k, fan_in, fan_out]).require_grad()),
                    bias: Param::initialized(ParamId::new(), uniform([k, 1, fan_out]).require_grad()),
                }
            })
            .collect();
        Self { layers }
    }

    /// `x: [1 or k, B, in]` → `[k, B, out]`; a leading 1 feeds the same input to all `k`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |x, (i, layer)| {
            let y = x.matmul(layer.weight.val()) + layer.bias.val();
            if i < last { activation::relu(y) } else { y }
        })
    }

    /// The first MLP alone, `x: [1, B, in]` → `[1, B, out]`, with its parameters detached:
    /// gradients flow to `x` only (TD3's actor loss through `Q1`).
    pub fn forward_first_detached(&self, x: Tensor<3>) -> Tensor<3> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |x, (i, layer)| {
            let w = layer.weight.val().detach().narrow(0, 0, 1);
            let b = layer.bias.val().detach().narrow(0, 0, 1);
            let y = x.matmul(w) + b;
            if i < last { activation::relu(y) } else { y }
        })
    }

    /// All parameters copied to the host, layer by layer, weight before bias.
    pub fn values(&self) -> Vec<f32> {
        let mut out = Vec::new();
        for layer in &self.layers {
            for p in [&layer.weight, &layer.bias] {
                out.extend_from_slice(p.val().into_data().as_slice::<f32>().expect("f32 parameters"));
            }
        }
        out
    }

    /// Polyak averaging of a target network (plain device, see [`Module::valid`]) towards
    /// `online` (autodiff device): `θ ← (1 − τ)·θ + τ·θ_online`, keeping parameter ids.
    pub fn soft_update(&mut self, online: &MlpStack, tau: f32) {
        let mix = |target: &mut Param<Tensor<3>>, source: &Param<Tensor<3>>| {
            let value = target.val().mul_scalar(1.0 - tau) + source.val().detach().inner().mul_scalar(tau);
            *target = Param::initialized(target.id, value);
        };
        for (t, o) in self.layers.iter_mut().zip(&online.layers) {
            mix(&mut t.weight, &o.weight);
            mix(&mut t.bias, &o.bias);
        }
    }
}
