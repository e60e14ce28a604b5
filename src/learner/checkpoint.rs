//! Learner checkpoints: `GPUCURLN`, a format number, a JSON header (config, counters, the
//! tensors' names and shapes), then every tensor as little-endian `f32`: the networks' weights
//! (`policy/…`, `icm/…`), Adam's moments (`adam/policy/{m,v}/…`, `adam/icm/{m,v}/…`) and the
//! intrinsic-reward normaliser (`norm/ret`, `norm/mean`, `norm/var`; its count is in the
//! header) and, with the episodic bonus, its memories (`episodic/len`, `episodic/mem`,
//! `episodic/head`), and with self-imitation its buffer and episodes in progress (`sil/head`,
//! `sil/ring`, `sil/open`; observation words as their bit patterns; `sil/priority`, the slots'
//! draw priorities, absent from older checkpoints).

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

/// Flat host arrays as named checkpoint entries (the episodic memories, the self-imitation
/// buffer).
fn flat_entries<const K: usize>(entries: [(&str, Vec<f32>); K]) -> Vec<NamedParam> {
    entries
        .into_iter()
        .map(|(p, values)| NamedParam {
            path: p.into(),
            shape: vec![values.len()],
            values,
        })
        .collect()
}

/// The values of the entries `names`, if the checkpoint holds every one of them.
fn find_entries<'a, const K: usize>(
    tensors: &'a [NamedParam],
    names: [&str; K],
) -> Option<[&'a [f32]; K]> {
    let mut out = [&[][..]; K];
    for (slot, name) in out.iter_mut().zip(names) {
        *slot = &tensors.iter().find(|t| t.path == name)?.values[..];
    }
    Some(out)
}

const EPISODIC: [&str; 3] = ["episodic/len", "episodic/mem", "episodic/head"];
const SIL: [&str; 3] = ["sil/head", "sil/ring", "sil/open"];
/// Saved beside [`SIL`]; a checkpoint without it (older) gives every slot the priority of a new one.
const SIL_PRIORITY: &str = "sil/priority";

fn episodic_params(l: &Learner) -> Vec<NamedParam> {
    if l.episodic.mem.is_empty() {
        return Vec::new();
    }
    let (lens, all, head) = l.episodic.to_flat();
    flat_entries([(EPISODIC[0], lens), (EPISODIC[1], all), (EPISODIC[2], head)])
}

fn restore_episodic(l: &mut Learner, tensors: &[NamedParam], what: &str) -> Result<()> {
    if let Some([lens, all, head]) = find_entries(tensors, EPISODIC) {
        l.episodic = crate::algo::episodic::EpisodicMemory::from_flat(lens, all, head, what)?;
    }
    Ok(())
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

/// Parse a learner file held in memory. Every length is checked against the bytes that are
/// there before anything is allocated, so no input panics or asks for unbounded memory.
fn parse_checkpoint(bytes: &[u8], path: &Path) -> Result<Loaded> {
    let bad = |what: String| Error::Usage(format!("{}: {what}", path.display()));
    let mut r = bytes;
    let mut take = |n: usize, what: &str| -> Result<&[u8]> {
        if r.len() < n {
            return Err(bad(format!(
                "learner checkpoint truncated while reading {what}"
            )));
        }
        let (a, b) = r.split_at(n);
        r = b;
        Ok(a)
    };
    if take(8, "the magic bytes")? != MAGIC {
        return Err(bad(
            "not a gpucur learner checkpoint (bad magic bytes)".into()
        ));
    }
    let format = u32::from_le_bytes(take(4, "the format")?.try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(bad(format!(
            "checkpoint format {format}, this build reads format {FORMAT}"
        )));
    }
    let hlen = u64::from_le_bytes(take(8, "the header length")?.try_into().expect("8 bytes"));
    let hlen = usize::try_from(hlen).unwrap_or(usize::MAX);
    let header: Header =
        serde_json::from_slice(take(hlen, "the header")?).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })?;
    let mut tensors = Vec::with_capacity(header.tensors.len().min(4096));
    for e in &header.tensors {
        let n = e
            .shape
            .iter()
            .try_fold(1usize, |n, d| n.checked_mul(*d))
            .and_then(|n| n.checked_mul(4))
            .unwrap_or(usize::MAX);
        let buf = take(n, &e.name)?;
        tensors.push(NamedParam {
            path: e.name.clone(),
            shape: e.shape.clone(),
            values: buf
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        });
    }
    if !r.is_empty() {
        return Err(bad(format!(
            "{} unexpected bytes after the last tensor",
            r.len()
        )));
    }
    Ok(Loaded { header, tensors })
}

fn read_checkpoint(path: &Path) -> Result<Loaded> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| Error::io(path, e))?;
    parse_checkpoint(&bytes, path)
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

fn sil_params(l: &Learner) -> Vec<NamedParam> {
    if l.cfg.sil_coef <= 0.0 {
        return Vec::new();
    }
    let (head, ring, open) = l.sil.to_flat();
    flat_entries([
        (SIL[0], head),
        (SIL[1], ring),
        (SIL[2], open),
        (SIL_PRIORITY, l.sil.priorities_flat()),
    ])
}

fn restore_sil(l: &mut Learner, tensors: &[NamedParam], what: &str) -> Result<()> {
    if let Some([head, ring, open]) = find_entries(tensors, SIL) {
        l.sil = crate::algo::sil::SilBuffer::from_flat(head, ring, open, what)?;
        if let Some([p]) = find_entries(tensors, [SIL_PRIORITY]) {
            l.sil.restore_priorities(p, what)?;
        }
    }
    Ok(())
}

impl Learner {
    /// The complete learner (config, weights, optimiser state, counters) as the bytes of a
    /// learner checkpoint (what [`Learner::save`] writes and [`Learner::from_bytes`] reads).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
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
        if let Some(rnd) = &self.rnd {
            add("icm", named_params(rnd)?);
        }
        tensors.extend(adam_params(&self.adam_policy, "adam/policy")?);
        tensors.extend(adam_params(&self.adam_icm, "adam/icm")?);
        tensors.extend(norm_params(self)?);
        tensors.extend(episodic_params(self));
        tensors.extend(sil_params(self));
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
        let hbytes = serde_json::to_vec(&header).expect("the header serialises");
        let mut out = Vec::with_capacity(
            20 + hbytes.len() + tensors.iter().map(|t| 4 * t.values.len()).sum::<usize>(),
        );
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT.to_le_bytes());
        out.extend_from_slice(&(hbytes.len() as u64).to_le_bytes());
        out.extend_from_slice(&hbytes);
        for t in &tensors {
            out.extend(t.values.iter().flat_map(|v| v.to_le_bytes()));
        }
        Ok(out)
    }

    /// Write [`Learner::to_bytes`] to `path`, atomically (a temporary file next to it, then a
    /// rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = self.to_bytes()?;
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        let io = |e| Error::io(&tmp, e);
        let written = std::fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(&bytes)?;
            f.sync_all()
        });
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))?;
        Ok(())
    }

    /// A learner exactly as it was saved (config, weights, optimiser state, counters), on
    /// `device`. Continuing it gives the same updates as the uninterrupted learner.
    pub fn load(path: &Path, device: Device) -> Result<Learner> {
        Self::from_loaded(read_checkpoint(path)?, path, device)
    }

    /// [`Learner::load`] from bytes in memory; `path` names them in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path, device: Device) -> Result<Learner> {
        Self::from_loaded(parse_checkpoint(bytes, path)?, path, device)
    }

    fn from_loaded(loaded: Loaded, path: &Path, device: Device) -> Result<Learner> {
        let Loaded { header, tensors } = loaded;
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
        if let Some(rnd) = l.rnd.take() {
            l.rnd = Some(load_params(rnd, &strip(&tensors, "icm"), &what("icm"))?);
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
        restore_episodic(&mut l, &tensors, &path.display().to_string())?;
        restore_sil(&mut l, &tensors, &path.display().to_string())?;
        l.updates = header.updates;
        l.transitions = header.transitions;
        l.policy_infer = l.policy.valid();
        Ok(l)
    }

    /// Replace the weights of `parts` with a checkpoint's (fine-tuning: optimiser state and
    /// counters stay this learner's). The networks must have the same shapes.
    pub fn load_parts(&mut self, path: &Path, parts: &[Part]) -> Result<()> {
        self.load_parts_from(read_checkpoint(path)?, path, parts)
    }

    /// [`Learner::load_parts`] from the bytes of a learner checkpoint; `path` names them.
    pub fn load_parts_from_bytes(
        &mut self,
        bytes: &[u8],
        path: &Path,
        parts: &[Part],
    ) -> Result<()> {
        self.load_parts_from(parse_checkpoint(bytes, path)?, path, parts)
    }

    fn load_parts_from(&mut self, loaded: Loaded, path: &Path, parts: &[Part]) -> Result<()> {
        let Loaded { header, tensors } = loaded;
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
                    } else if let Some(rnd) = self.rnd.take() {
                        self.rnd = Some(load_params(rnd, &src, &what("icm"))?);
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
