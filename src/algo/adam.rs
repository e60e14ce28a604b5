//! Adam with per-module global-norm gradient clipping, over gradients keyed by parameter path.
//!
//! Written here rather than taken from `burn-optim` for two reasons: the reference code clips
//! the *global* norm of each module's gradients (burn's `GradientClipping::Norm` clips each
//! tensor on its own), and a checkpoint must hold the optimiser state exactly and load it onto
//! the learner's own device (burn's `ModuleOptimizer::load_record` places state on
//! `Device::default()`, a wgpu device when that feature is on). The update is TensorFlow's:
//!
//! ```text
//! m ← β1 m + (1 − β1) g        v ← β2 v + (1 − β2) g²
//! θ ← θ − lr · sqrt(1 − β2^t) / (1 − β1^t) · m / (sqrt(v) + ε)
//! ```

use std::collections::BTreeMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Gradients;
use burn::tensor::Tensor;

use crate::model::total_sum;

/// Gradients of one module, flattened, keyed by parameter path (plain tensors, no autodiff).
#[derive(Debug, Clone, Default)]
pub struct Grads {
    /// Path → flattened gradient.
    pub map: BTreeMap<String, Tensor<1>>,
}

struct Collect<'a> {
    stack: Vec<String>,
    grads: &'a Gradients,
    out: BTreeMap<String, Tensor<1>>,
}

impl ModuleVisitor for Collect<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.stack.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.stack.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = param.val().grad(self.grads) {
            let n = g.shape().num_elements();
            self.out.insert(self.stack.join("."), g.reshape([n]));
        }
    }
}

impl Grads {
    /// The gradients `grads` holds for the parameters of `module`.
    pub fn collect<M: Module>(module: &M, grads: &Gradients) -> Grads {
        let mut c = Collect {
            stack: Vec::new(),
            grads,
            out: BTreeMap::new(),
        };
        module.visit(&mut c);
        Grads { map: c.out }
    }

    /// No gradient at all.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// Add `other` (gradient accumulation over chunks of a batch).
    pub fn accumulate(&mut self, other: Grads) {
        for (k, g) in other.map {
            match self.map.remove(&k) {
                Some(prev) => {
                    self.map.insert(k, prev + g);
                }
                None => {
                    self.map.insert(k, g);
                }
            }
        }
    }

    /// The global L2 norm over all gradients, `[1]`, on the device.
    pub fn global_norm(&self) -> Option<Tensor<1>> {
        self.map
            .values()
            .map(|g| total_sum(g.clone().square()))
            .reduce(|a, b| a + b)
            .map(|s| s.sqrt())
    }

    /// Scale every gradient so that the global norm is at most `max_norm` (TensorFlow's
    /// `clip_by_global_norm`: factor `max_norm / max(norm, max_norm)`). Returns the norm before
    /// clipping. `max_norm <= 0` leaves the gradients unchanged.
    pub fn clip_global_norm(&mut self, max_norm: f32) -> Option<Tensor<1>> {
        let norm = self.global_norm()?;
        if max_norm > 0.0 {
            let factor = norm
                .clone()
                .clamp_min(max_norm)
                .recip()
                .mul_scalar(max_norm);
            for g in self.map.values_mut() {
                *g = g.clone() * factor.clone();
            }
        }
        Some(norm)
    }
}

/// Adam state for one module.
#[derive(Debug, Clone)]
pub struct Adam {
    /// β1.
    pub beta1: f64,
    /// β2.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
    /// Steps taken.
    pub step: u64,
    /// First moments by parameter path.
    pub m: BTreeMap<String, Tensor<1>>,
    /// Second moments by parameter path.
    pub v: BTreeMap<String, Tensor<1>>,
}

struct Step<'a> {
    stack: Vec<String>,
    adam: &'a mut Adam,
    grads: &'a Grads,
    lr_t: f64,
}

impl ModuleMapper for Step<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.stack.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.stack.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let path = self.stack.join(".");
        let Some(g) = self.grads.map.get(&path) else {
            return param;
        };
        let (id, tensor, mapper) = param.consume();
        let dims = tensor.dims();
        let n = g.dims()[0];
        let p = tensor.detach().without_autodiff().reshape([n]);
        let (b1, b2) = (self.adam.beta1 as f32, self.adam.beta2 as f32);
        let m = match self.adam.m.remove(&path) {
            Some(m) => m.mul_scalar(b1) + g.clone().mul_scalar(1.0 - b1),
            None => g.clone().mul_scalar(1.0 - b1),
        };
        let v = match self.adam.v.remove(&path) {
            Some(v) => v.mul_scalar(b2) + g.clone().square().mul_scalar(1.0 - b2),
            None => g.clone().square().mul_scalar(1.0 - b2),
        };
        let update = m
            .clone()
            .div(v.clone().sqrt().add_scalar(self.adam.eps as f32));
        let p = p - update.mul_scalar(self.lr_t as f32);
        self.adam.m.insert(path.clone(), m);
        self.adam.v.insert(path, v);
        let p = p.reshape(dims).autodiff().require_grad();
        Param::from_mapped_value(id, p, mapper)
    }
}

impl Adam {
    /// A fresh optimiser.
    pub fn new(beta1: f64, beta2: f64, eps: f64) -> Adam {
        Adam {
            beta1,
            beta2,
            eps,
            step: 0,
            m: BTreeMap::new(),
            v: BTreeMap::new(),
        }
    }

    /// One step of `module` (an autodiff module) along `grads` with learning rate `lr`.
    pub fn step<M: Module>(&mut self, module: M, grads: &Grads, lr: f64) -> M {
        self.step += 1;
        let t = self.step as i32;
        let lr_t = lr * (1.0 - self.beta2.powi(t)).sqrt() / (1.0 - self.beta1.powi(t));
        let mut s = Step {
            stack: Vec::new(),
            adam: self,
            grads,
            lr_t,
        };
        module.map(&mut s)
    }
}
