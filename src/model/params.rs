//! Parameters by path (`encoder.convs.0.weight`, ...): read them out (checkpoints, tests) and
//! put values back with shape checks (checkpoint loading, finite-difference tests).

use std::collections::BTreeMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Tensor, TensorData};

use crate::error::{Error, Result};

/// One parameter: its path, shape and values (row-major `f32`).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedParam {
    /// Dotted module path.
    pub path: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Values.
    pub values: Vec<f32>,
}

struct PathStack(Vec<String>);

impl PathStack {
    fn push(&mut self, name: &str) {
        self.0.push(name.to_string());
    }
    fn pop(&mut self) {
        self.0.pop();
    }
    fn path(&self) -> String {
        self.0.join(".")
    }
}

struct Flat {
    stack: PathStack,
    out: Vec<(String, Vec<usize>, Tensor<1>)>,
}

impl ModuleVisitor for Flat {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.stack.push(name);
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.stack.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().without_autodiff();
        let shape = t.dims().to_vec();
        let n: usize = shape.iter().product();
        self.out.push((self.stack.path(), shape, t.reshape([n])));
    }
}

/// Every float parameter of `module`, flattened, in visit order, still on the device.
pub fn flat_params<M: Module>(module: &M) -> Vec<(String, Vec<usize>, Tensor<1>)> {
    let mut v = Flat {
        stack: PathStack(Vec::new()),
        out: Vec::new(),
    };
    module.visit(&mut v);
    v.out
}

/// Every float parameter of `module` read back to the host, in visit order.
pub fn named_params<M: Module>(module: &M) -> Result<Vec<NamedParam>> {
    flat_params(module)
        .into_iter()
        .map(|(path, shape, t)| {
            let values = t
                .into_data()
                .try_into_vec_as::<f32>()
                .map_err(|e| Error::Usage(format!("reading parameter {path}: {e:?}")))?;
            Ok(NamedParam {
                path,
                shape,
                values,
            })
        })
        .collect()
}

struct Load<'a> {
    stack: PathStack,
    values: &'a BTreeMap<String, NamedParam>,
    used: usize,
    errors: Vec<String>,
    what: &'a str,
}

impl ModuleMapper for Load<'_> {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.stack.push(name);
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.stack.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let path = self.stack.path();
        let Some(np) = self.values.get(&path) else {
            self.errors
                .push(format!("{}: parameter {path} is missing", self.what));
            return param;
        };
        let (id, tensor, mapper) = param.consume();
        let dims = tensor.dims();
        if np.shape != dims.to_vec() {
            self.errors.push(format!(
                "{}: parameter {path} has shape {:?}, the network expects {:?}",
                self.what, np.shape, dims
            ));
            return Param::from_mapped_value(id, tensor, mapper);
        }
        self.used += 1;
        let device = tensor.device();
        let require = tensor.is_require_grad();
        let mut t = Tensor::<D>::from_data(TensorData::new(np.values.clone(), dims), &device);
        if require {
            t = t.require_grad();
        }
        Param::from_mapped_value(id, t, mapper)
    }
}

/// `module` with every float parameter replaced by the value of the same path in `values`.
/// Missing, extra or misshapen parameters are an error naming them (`what` says which network).
pub fn load_params<M: Module>(module: M, values: &[NamedParam], what: &str) -> Result<M> {
    let map: BTreeMap<String, NamedParam> =
        values.iter().map(|p| (p.path.clone(), p.clone())).collect();
    let mut l = Load {
        stack: PathStack(Vec::new()),
        values: &map,
        used: 0,
        errors: Vec::new(),
        what,
    };
    let module = module.map(&mut l);
    if l.used != map.len() && l.errors.is_empty() {
        let known: std::collections::BTreeSet<String> = flat_params(&module)
            .into_iter()
            .map(|(p, _, _)| p)
            .collect();
        let extra: Vec<&String> = map.keys().filter(|k| !known.contains(*k)).collect();
        l.errors.push(format!(
            "{what}: parameters {extra:?} do not belong to this network"
        ));
    }
    if !l.errors.is_empty() {
        return Err(Error::Usage(l.errors.join("; ")));
    }
    Ok(module)
}
