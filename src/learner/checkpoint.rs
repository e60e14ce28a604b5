//! Learner checkpoints: `GPUCURLN`, a format number, a JSON header (config, counters, the
//! tensors' names and shapes), then every tensor as little-endian `f32`: the networks' weights
//! (`policy/…`, `icm/…`), Adam's moments (`adam/policy/{m,v}/…`, `adam/icm/{m,v}/…`) and the
//! intrinsic-reward normaliser (`norm/ret`, `norm/mean`, `norm/var`; its count is in the
//! header).

use std::io::{Read, Write};
use std::path::Path;

use burn::module::Module;
use burn::tensor::{DType, Device, Tensor, TensorData};

use super::{Learner, Part};
use crate::algo::LearnerConfig;
use crate::algo::adam::Adam;
use crate::error::{Error, Result};
use crate::model::params::{NamedParam, load_params, named_params};

const MAGIC: &[u8; 8] = b"GPUCURLN";
const FORMAT: u32 = 1;

#[derive(serde::Serialize, serde::Deserialize)]
struct TensorEntry {
    name: String,
    shape: Vec<usize>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    format: u32,
    crate_version: String,
    config: LearnerConfig,
    num_actions: usize,
    seed: u64,
    updates: u64,
    transitions: u64,
    adam_policy_step: u64,
    adam_icm_step: u64,
    /// Values the intrinsic-reward normaliser has seen (0 in checkpoints written before it).
    #[serde(default)]
    norm_count: f64,
    tensors: Vec<TensorEntry>,
}

/// A flat device tensor as a named checkpoint entry (its read-back error names `path`).
fn flat_param(path: String, t: &Tensor<1>) -> Result<NamedParam> {
    let values = t
        .clone()
        .into_data()
        .try_into_vec_as::<f32>()
        .map_err(|e| Error::Usage(format!("reading {path}: {e:?}")))?;
    Ok(NamedParam {
        path,
        shape: vec![values.len()],
        values,
    })
}

/// A checkpoint entry's values as a flat tensor on `device`.
fn flat_tensor(values: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = values.len();
    Tensor::from_data(TensorData::new(values, [n]), (device, DType::F32))
}

fn norm_params(l: &Learner) -> Result<Vec<NamedParam>> {
    let n = &l.norm;
    let mut out = Vec::new();
    if let Some(r) = &n.ret {
        out.push(flat_param("norm/ret".into(), r)?);
    }
    out.push(flat_param("norm/mean".into(), &n.mean)?);
    out.push(flat_param("norm/var".into(), &n.var)?);
    Ok(out)
}

fn restore_norm(l: &mut Learner, tensors: &[NamedParam], count: f64) {
    let dev = l.device.clone();
    let get = |name: &str| {
        tensors
            .iter()
            .find(|t| t.path == name)
            .map(|t| flat_tensor(t.values.clone(), &dev))
    };
    l.norm.ret = get("norm/ret");
    if let Some(m) = get("norm/mean") {
        l.norm.mean = m;
    }
    if let Some(v) = get("norm/var") {
        l.norm.var = v;
    }
    l.norm.count = count;
}

fn adam_params(adam: &Adam, prefix: &str) -> Result<Vec<NamedParam>> {
    let mut out = Vec::new();
    for (kind, map) in [("m", &adam.m), ("v", &adam.v)] {
        for (path, t) in map {
            out.push(flat_param(format!("{prefix}/{kind}/{path}"), t)?);
        }
    }
    Ok(out)
}

struct Loaded {
    header: Header,
    tensors: Vec<NamedParam>,
}

fn read_checkpoint(path: &Path) -> Result<Loaded> {
    let io = |e| Error::io(path, e);
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut magic = [0u8; 8];
    f.read_exact(&mut magic).map_err(io)?;
    if &magic != MAGIC {
        return Err(Error::Usage(format!(
            "{}: not a gpucur learner checkpoint (bad magic bytes)",
            path.display()
        )));
    }
    let mut b4 = [0u8; 4];
    f.read_exact(&mut b4).map_err(io)?;
    let format = u32::from_le_bytes(b4);
    if format != FORMAT {
        return Err(Error::Usage(format!(
            "{}: checkpoint format {format}, this build reads format {FORMAT}",
            path.display()
        )));
    }
    let mut b8 = [0u8; 8];
    f.read_exact(&mut b8).map_err(io)?;
    let hlen = u64::from_le_bytes(b8) as usize;
    if hlen > 64 << 20 {
        return Err(Error::Usage(format!(
            "{}: checkpoint header of {hlen} bytes is implausible (corrupt file?)",
            path.display()
        )));
    }
    let mut hbuf = vec![0u8; hlen];
    f.read_exact(&mut hbuf).map_err(io)?;
    let header: Header = serde_json::from_slice(&hbuf).map_err(|source| Error::Json {
        path: path.to_path_buf(),
        source,
    })?;
    let mut tensors = Vec::with_capacity(header.tensors.len());
    for e in &header.tensors {
        let n: usize = e.shape.iter().product();
        let mut buf = vec![0u8; n * 4];
        f.read_exact(&mut buf).map_err(|err| {
            Error::Usage(format!(
                "{}: checkpoint truncated while reading {}: {err}",
                path.display(),
                e.name
            ))
        })?;
        tensors.push(NamedParam {
            path: e.name.clone(),
            shape: e.shape.clone(),
            values: buf
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        });
    }
    let mut rest = Vec::new();
    f.read_to_end(&mut rest).map_err(io)?;
    if !rest.is_empty() {
        return Err(Error::Usage(format!(
            "{}: {} unexpected bytes after the last tensor",
            path.display(),
            rest.len()
        )));
    }
    Ok(Loaded { header, tensors })
}

/// The parameters under `prefix/` with the prefix removed.
fn strip(tensors: &[NamedParam], prefix: &str) -> Vec<NamedParam> {
    let p = format!("{prefix}/");
    tensors
        .iter()
        .filter_map(|t| {
            t.path.strip_prefix(&p).map(|rest| NamedParam {
                path: rest.to_string(),
                shape: t.shape.clone(),
                values: t.values.clone(),
            })
        })
        .collect()
}

fn restore_adam(adam: &mut Adam, tensors: &[NamedParam], prefix: &str, step: u64, device: &Device) {
    adam.step = step;
    adam.m.clear();
    adam.v.clear();
    for (kind, map) in [("m", &mut adam.m), ("v", &mut adam.v)] {
        for t in strip(tensors, &format!("{prefix}/{kind}")) {
            map.insert(t.path, flat_tensor(t.values, device));
        }
    }
}

impl Learner {
    /// Write the complete learner (config, weights, optimiser state, counters) to `path`,
    /// atomically (a temporary file next to it, then a rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut tensors: Vec<NamedParam> = Vec::new();
        let mut add = |prefix: &str, v: Vec<NamedParam>| {
            tensors.extend(v.into_iter().map(|mut p| {
                p.path = format!("{prefix}/{}", p.path);
                p
            }))
        };
        add("policy", named_params(&self.policy)?);
        if let Some(icm) = &self.icm {
            add("icm", named_params(icm)?);
        }
        if let Some(px) = &self.pixels {
            add("icm", named_params(px)?);
        }
        tensors.extend(adam_params(&self.adam_policy, "adam/policy")?);
        tensors.extend(adam_params(&self.adam_icm, "adam/icm")?);
        tensors.extend(norm_params(self)?);
        let header = Header {
            format: FORMAT,
            crate_version: crate::VERSION.to_string(),
            config: self.cfg.clone(),
            num_actions: self.num_actions,
            seed: self.seed,
            updates: self.updates,
            transitions: self.transitions,
            adam_policy_step: self.adam_policy.step,
            adam_icm_step: self.adam_icm.step,
            norm_count: self.norm.count,
            tensors: tensors
                .iter()
                .map(|t| TensorEntry {
                    name: t.path.clone(),
                    shape: t.shape.clone(),
                })
                .collect(),
        };
        let hbytes = serde_json::to_vec(&header).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        let io = |e| Error::io(&tmp, e);
        {
            let f = std::fs::File::create(&tmp).map_err(io)?;
            let mut w = std::io::BufWriter::new(f);
            w.write_all(MAGIC).map_err(io)?;
            w.write_all(&FORMAT.to_le_bytes()).map_err(io)?;
            w.write_all(&(hbytes.len() as u64).to_le_bytes())
                .map_err(io)?;
            w.write_all(&hbytes).map_err(io)?;
            for t in &tensors {
                let bytes: Vec<u8> = t.values.iter().flat_map(|v| v.to_le_bytes()).collect();
                w.write_all(&bytes).map_err(io)?;
            }
            let f = w
                .into_inner()
                .map_err(|e| Error::io(&tmp, e.into_error()))?;
            f.sync_all().map_err(io)?;
        }
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
        Ok(())
    }

    /// A learner exactly as it was saved (config, weights, optimiser state, counters), on
    /// `device`. Continuing it gives the same updates as the uninterrupted learner.
    pub fn load(path: &Path, device: Device) -> Result<Learner> {
        let Loaded { header, tensors } = read_checkpoint(path)?;
        let mut l = Learner::new(
            header.config.clone(),
            header.num_actions,
            device,
            header.seed,
        )?;
        let what = |w: &str| format!("{}: {w}", path.display());
        l.policy = load_params(l.policy, &strip(&tensors, "policy"), &what("policy"))?;
        if let Some(icm) = l.icm.take() {
            l.icm = Some(load_params(icm, &strip(&tensors, "icm"), &what("icm"))?);
        }
        if let Some(px) = l.pixels.take() {
            l.pixels = Some(load_params(px, &strip(&tensors, "icm"), &what("icm"))?);
        }
        let dev = l.device.clone();
        restore_adam(
            &mut l.adam_policy,
            &tensors,
            "adam/policy",
            header.adam_policy_step,
            &dev,
        );
        restore_adam(
            &mut l.adam_icm,
            &tensors,
            "adam/icm",
            header.adam_icm_step,
            &dev,
        );
        restore_norm(&mut l, &tensors, header.norm_count);
        l.updates = header.updates;
        l.transitions = header.transitions;
        l.policy_infer = l.policy.valid();
        Ok(l)
    }

    /// Replace the weights of `parts` with a checkpoint's (fine-tuning: optimiser state and
    /// counters stay this learner's). The networks must have the same shapes.
    pub fn load_parts(&mut self, path: &Path, parts: &[Part]) -> Result<()> {
        let Loaded { header, tensors } = read_checkpoint(path)?;
        let what = |w: &str| format!("{}: {w}", path.display());
        for part in parts {
            match part {
                Part::Policy => {
                    let p = self.policy.clone();
                    self.policy = load_params(p, &strip(&tensors, "policy"), &what("policy"))?;
                    self.policy_infer = self.policy.valid();
                }
                Part::Icm => {
                    let src = strip(&tensors, "icm");
                    if src.is_empty() {
                        return Err(Error::Usage(format!(
                            "{}: the checkpoint has no curiosity network (its curiosity is {})",
                            path.display(),
                            header.config.curiosity
                        )));
                    }
                    if let Some(icm) = self.icm.take() {
                        self.icm = Some(load_params(icm, &src, &what("icm"))?);
                    } else if let Some(px) = self.pixels.take() {
                        self.pixels = Some(load_params(px, &src, &what("icm"))?);
                    } else {
                        return Err(Error::Usage(format!(
                            "this learner has no curiosity network (curiosity {}), so it cannot \
                             load the icm part of {}",
                            self.cfg.curiosity,
                            path.display()
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}
