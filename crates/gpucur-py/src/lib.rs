//! `gpucur._gpucur`: the batched envs of `gpucur` as a Python extension (PyO3, abi3).
//!
//! This is the thin native half of the `gpucur` Python package; the Gymnasium vector env is
//! Python (`python/gpucur/vector.py`). Arrays cross the boundary as bytes: the observation
//! batch is copied once, from the env's buffer straight into a `bytearray` that Python wraps
//! with `numpy.frombuffer` (no second copy). Small per-env columns (rewards, flags, infos)
//! travel the same way. The rust-numpy crate is not used on purpose: it switches on `std`
//! features of `num-complex`/`num-integer`, which the learner's `gemm` shares, so building the
//! wheel would recompile burn and gpucur itself instead of reusing the CLI's release target.

use std::sync::Mutex;

use gpucur::env::maze::{self, MazeEnv, MazeInfo};
use gpucur::env::platformer::{self, PlatState, Prepared};
use gpucur::env::{EnvConfig, EnvKind, EpisodeSummary, OBS_BYTES, VecEnv};
use gpucur::gpu::{Backend, BackendChoice};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes};

/// A column for Python: (name, numpy dtype string, little-endian bytes).
type Column<'py> = (&'static str, &'static str, Bound<'py, PyBytes>);

fn err(e: gpucur::Error) -> PyErr {
    match e {
        gpucur::Error::Usage(_) | gpucur::Error::Config(_) | gpucur::Error::Parse { .. } => {
            PyValueError::new_err(e.to_string())
        }
        other => PyRuntimeError::new_err(other.to_string()),
    }
}

enum Game {
    Maze(Box<MazeEnv>),
    /// The env plus its prepared level, kept for pictures (`render`).
    Platformer(Box<dyn VecEnv>, Box<Prepared>),
}

impl Game {
    fn env(&mut self) -> &mut dyn VecEnv {
        match self {
            Game::Maze(m) => m.as_mut(),
            Game::Platformer(e, _) => e.as_mut(),
        }
    }
}

/// A batch of gpucur envs on one backend: the native object behind `gpucur.make_vec`.
#[pyclass(module = "gpucur._gpucur", name = "RawEnv")]
struct RawEnv {
    game: Mutex<Game>,
    kind: EnvKind,
    num_envs: usize,
    num_actions: usize,
    action_names: Vec<&'static str>,
    max_episode_steps: u32,
    backend: &'static str,
    device: String,
}

fn backend_of(name: &str) -> PyResult<Backend> {
    let choice = match name {
        "auto" => BackendChoice::Auto,
        "cpu" => BackendChoice::Cpu,
        "wgpu" => BackendChoice::Wgpu,
        other => {
            return Err(PyValueError::new_err(format!(
                "backend must be 'auto', 'cpu' or 'wgpu', not {other:?}"
            )));
        }
    };
    // `auto` skips software adapters (lavapipe): Python needs every observation on the host,
    // where the CPU twin makes them without a device read.
    Backend::resolve(choice, false).map_err(err)
}

fn bytes_of<'py, T: bytemuck::Pod>(py: Python<'py>, v: &[T]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, bytemuck::cast_slice(v))
}

impl RawEnv {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Game>> {
        self.game
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the env panicked earlier and is unusable"))
    }

    /// The observation batch, copied once from the env's buffer into a new `bytearray`.
    fn obs<'py>(&self, py: Python<'py>, g: &mut Game) -> PyResult<Bound<'py, PyByteArray>> {
        let obs = g.env().observations().map_err(err)?;
        PyByteArray::new_with(py, obs.len(), |dst| {
            dst.copy_from_slice(&obs);
            Ok(())
        })
    }
}

#[pymethods]
impl RawEnv {
    #[new]
    #[pyo3(signature = (env, num_envs, task, map, level, noise, no_reward, action_repeat, backend))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        env: &str,
        num_envs: usize,
        task: String,
        map: String,
        level: String,
        noise: bool,
        no_reward: bool,
        action_repeat: Option<u32>,
        backend: &str,
    ) -> PyResult<Self> {
        let cfg = config(env, task, map, level, noise, no_reward, action_repeat)?;
        let kind = cfg.kind;
        let backend = py.detach(|| backend_of(backend))?;
        let mut game = py
            .detach(|| -> gpucur::Result<Game> {
                Ok(match kind {
                    EnvKind::Maze => Game::Maze(Box::new(MazeEnv::new(&cfg, &backend, num_envs)?)),
                    EnvKind::Platformer => Game::Platformer(
                        platformer::make(&cfg, &backend, num_envs)?,
                        Box::new(platformer::prepare(&cfg, num_envs)?),
                    ),
                })
            })
            .map_err(err)?;
        let spec = game.env().spec().clone();
        Ok(RawEnv {
            game: Mutex::new(game),
            kind,
            num_envs: spec.num_envs,
            num_actions: spec.num_actions,
            max_episode_steps: spec.max_episode_steps(),
            action_names: spec.action_names,
            backend: backend.name(),
            device: backend.describe(),
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }
    #[getter]
    fn num_actions(&self) -> usize {
        self.num_actions
    }
    #[getter]
    fn action_names(&self) -> Vec<&'static str> {
        self.action_names.clone()
    }
    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.max_episode_steps
    }
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend
    }
    #[getter]
    fn device(&self) -> String {
        self.device.clone()
    }
    #[getter]
    fn kind(&self) -> String {
        self.kind.to_string()
    }

    /// Start episode 0 of every env under `seed`; returns the observation bytes.
    fn reset<'py>(&self, py: Python<'py>, seed: u32) -> PyResult<Bound<'py, PyByteArray>> {
        py.detach(|| -> PyResult<()> { self.lock()?.env().reset(seed).map_err(err) })?;
        let mut g = self.lock()?;
        g.env().take_finished().map_err(err)?;
        self.obs(py, &mut g)
    }

    /// One agent step. `actions` holds `num_envs` little-endian `u32`s (checked here too).
    /// Returns (observation bytes, f32 rewards, u32 terminated, u32 truncated).
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &[u8],
    ) -> PyResult<(
        Bound<'py, PyByteArray>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
        Bound<'py, PyBytes>,
    )> {
        if actions.len() != self.num_envs * 4 {
            return Err(PyValueError::new_err(format!(
                "step: got {} action bytes, expected {} (num_envs u32s)",
                actions.len(),
                self.num_envs * 4
            )));
        }
        let acts: Vec<u32> = bytemuck::pod_collect_to_vec(actions);
        py.detach(|| -> PyResult<()> { self.lock()?.env().step(&acts).map_err(err) })?;
        let mut g = self.lock()?;
        let obs = self.obs(py, &mut g)?;
        let sv = g.env().step_view().map_err(err)?;
        Ok((
            obs,
            bytes_of(py, &sv.rewards),
            bytes_of(py, &sv.terminated),
            bytes_of(py, &sv.truncated),
        ))
    }

    /// The current observation batch, copied once (what `step` returns; for the bench, which
    /// times this copy on its own).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyByteArray>> {
        let mut g = self.lock()?;
        self.obs(py, &mut g)
    }

    /// Per-env fields of the current state, as columns.
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Vec<Column<'py>>> {
        let mut g = self.lock()?;
        match &mut *g {
            Game::Maze(m) => {
                let infos: Vec<MazeInfo> = m.infos().map_err(err)?;
                Ok(maze_columns(py, &infos))
            }
            Game::Platformer(e, _) => {
                let bytes = e.state_bytes().map_err(err)?;
                let states: Vec<PlatState> = bytemuck::pod_collect_to_vec(&bytes);
                Ok(platformer_columns(py, &states))
            }
        }
    }

    /// The episodes that ended since the last call (at most one per env per step), as columns.
    fn take_finished<'py>(&self, py: Python<'py>) -> PyResult<Vec<Column<'py>>> {
        let done = self.lock()?.env().take_finished().map_err(err)?;
        Ok(summary_columns(py, &done))
    }

    /// The last observation of the most recently finished episode of `env`.
    fn final_observation<'py>(&self, py: Python<'py>, env: usize) -> PyResult<Bound<'py, PyBytes>> {
        if env >= self.num_envs {
            return Err(PyIndexError::new_err(format!(
                "env {env} is out of range ({} envs)",
                self.num_envs
            )));
        }
        let v = self.lock()?.env().final_observation(env).map_err(err)?;
        Ok(PyBytes::new(py, &v))
    }

    /// The raw per-env state structs (`#[repr(C)]`, as the shaders hold them).
    fn state_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let v = self.lock()?.env().state_bytes().map_err(err)?;
        Ok(PyBytes::new(py, &v))
    }

    /// RGB picture of env `env` for people: (height, width, bytes). The maze's 160×120 view
    /// (grey, the frame the observation is downscaled from) or the platformer's 240×204 screen.
    fn render<'py>(
        &self,
        py: Python<'py>,
        env: usize,
    ) -> PyResult<(u32, u32, Bound<'py, PyBytes>)> {
        if env >= self.num_envs {
            return Err(PyIndexError::new_err(format!(
                "env {env} is out of range ({} envs)",
                self.num_envs
            )));
        }
        let mut g = self.lock()?;
        let (h, w, rgb) = match &mut *g {
            Game::Maze(m) => {
                let s = m.states().map_err(err)?[env];
                let p = *m.params();
                let grey = maze::cpu::full_frame(
                    maze::cpu::World::new(m.world(), &p),
                    s.x,
                    s.y,
                    s.heading,
                );
                let rgb: Vec<u8> = grey.iter().flat_map(|&v| [v, v, v]).collect();
                (maze::tables::SRC_H, maze::tables::SRC_W, rgb)
            }
            Game::Platformer(e, prep) => {
                let bytes = e.state_bytes().map_err(err)?;
                let states: Vec<PlatState> = bytemuck::pod_collect_to_vec(&bytes);
                let rgb = platformer::render::view_rgb(prep, &states[env]);
                (platformer::gfx::CROP_H, platformer::gfx::CROP_W, rgb)
            }
        };
        Ok((h, w, PyBytes::new(py, &rgb)))
    }
}

fn config(
    env: &str,
    task: String,
    map: String,
    level: String,
    noise: bool,
    no_reward: bool,
    action_repeat: Option<u32>,
) -> PyResult<EnvConfig> {
    let kind = match env {
        "maze" => EnvKind::Maze,
        "platformer" => EnvKind::Platformer,
        other => {
            return Err(PyValueError::new_err(format!(
                "env must be 'maze' or 'platformer', not {other:?}"
            )));
        }
    };
    Ok(EnvConfig {
        kind,
        task,
        map,
        level,
        noise,
        no_reward,
        action_repeat,
        ..EnvConfig::default()
    })
}

/// The reference the tests hold the Python env to: `steps` steps of `make_env` (the path the
/// CLI uses) driven from Rust with `actions` (`steps * num_envs` little-endian `u32`s),
/// returning the concatenated bytes of the reset observation, then per step the observation,
/// rewards, terminated and truncated flags.
#[pyfunction]
#[pyo3(signature = (env, num_envs, task, map, level, noise, no_reward, action_repeat, backend, seed, actions))]
#[allow(clippy::too_many_arguments)]
fn reference_rollout<'py>(
    py: Python<'py>,
    env: &str,
    num_envs: usize,
    task: String,
    map: String,
    level: String,
    noise: bool,
    no_reward: bool,
    action_repeat: Option<u32>,
    backend: &str,
    seed: u32,
    actions: &[u8],
) -> PyResult<Bound<'py, PyBytes>> {
    let cfg = config(env, task, map, level, noise, no_reward, action_repeat)?;
    if actions.len() % (4 * num_envs.max(1)) != 0 {
        return Err(PyValueError::new_err(
            "actions must be whole steps of num_envs u32s",
        ));
    }
    let acts: Vec<u32> = bytemuck::pod_collect_to_vec(actions);
    let out = py.detach(|| -> PyResult<Vec<u8>> {
        let backend = backend_of(backend)?;
        let mut e = gpucur::env::make_env(&cfg, &backend, num_envs).map_err(err)?;
        e.reset(seed).map_err(err)?;
        let mut out = e.observations().map_err(err)?.into_owned();
        for a in acts.chunks(num_envs) {
            e.step(a).map_err(err)?;
            out.extend_from_slice(&e.observations().map_err(err)?);
            let sv = e.step_view().map_err(err)?;
            out.extend_from_slice(bytemuck::cast_slice(&sv.rewards));
            out.extend_from_slice(bytemuck::cast_slice(&sv.terminated));
            out.extend_from_slice(bytemuck::cast_slice(&sv.truncated));
        }
        Ok(out)
    })?;
    Ok(PyBytes::new(py, &out))
}

fn maze_columns<'py>(py: Python<'py>, infos: &[MazeInfo]) -> Vec<Column<'py>> {
    let col = |f: &dyn Fn(&MazeInfo) -> f64| infos.iter().map(f).collect::<Vec<f64>>();
    let ucol = |f: &dyn Fn(&MazeInfo) -> u32| infos.iter().map(f).collect::<Vec<u32>>();
    vec![
        ("x", "<f8", bytes_of(py, &col(&|i| i.x))),
        ("y", "<f8", bytes_of(py, &col(&|i| i.y))),
        ("heading", "<f8", bytes_of(py, &col(&|i| i.heading_deg))),
        ("room", "<u4", bytes_of(py, &ucol(&|i| i.area))),
        ("visited", "<u4", bytes_of(py, &ucol(&|i| i.visited))),
        (
            "visited_rooms",
            "<u4",
            bytes_of(py, &ucol(&|i| i.visited.count_ones())),
        ),
        (
            "episode_return",
            "<f4",
            bytes_of(
                py,
                &infos.iter().map(|i| i.episode_return).collect::<Vec<f32>>(),
            ),
        ),
        ("episode_length", "<u4", bytes_of(py, &ucol(&|i| i.length))),
        ("success", "<u4", bytes_of(py, &ucol(&|i| i.success as u32))),
        ("episode_index", "<u4", bytes_of(py, &ucol(&|i| i.episode))),
    ]
}

fn platformer_columns<'py>(py: Python<'py>, states: &[PlatState]) -> Vec<Column<'py>> {
    let icol = |f: &dyn Fn(&PlatState) -> i32| states.iter().map(f).collect::<Vec<i32>>();
    let ucol = |f: &dyn Fn(&PlatState) -> u32| states.iter().map(f).collect::<Vec<u32>>();
    vec![
        ("x", "<i4", bytes_of(py, &icol(&|s| s.x_px()))),
        ("y", "<i4", bytes_of(py, &icol(&|s| s.y_px()))),
        ("distance", "<i4", bytes_of(py, &icol(&|s| s.max_x))),
        (
            "episode_return",
            "<f4",
            bytes_of(
                py,
                &states.iter().map(|s| s.ep_return).collect::<Vec<f32>>(),
            ),
        ),
        ("episode_length", "<u4", bytes_of(py, &ucol(&|s| s.length))),
        ("episode_index", "<u4", bytes_of(py, &ucol(&|s| s.episode))),
    ]
}

fn summary_columns<'py>(py: Python<'py>, done: &[EpisodeSummary]) -> Vec<Column<'py>> {
    let ucol = |f: &dyn Fn(&EpisodeSummary) -> u32| done.iter().map(f).collect::<Vec<u32>>();
    vec![
        ("env", "<u4", bytes_of(py, &ucol(&|s| s.env))),
        ("episode_index", "<u4", bytes_of(py, &ucol(&|s| s.episode))),
        (
            "return",
            "<f4",
            bytes_of(
                py,
                &done.iter().map(|s| s.episode_return).collect::<Vec<f32>>(),
            ),
        ),
        ("length", "<u4", bytes_of(py, &ucol(&|s| s.length))),
        ("flags", "<u4", bytes_of(py, &ucol(&|s| s.flags))),
        ("visited", "<u4", bytes_of(py, &ucol(&|s| s.visited))),
        (
            "metric",
            "<i4",
            bytes_of(py, &done.iter().map(|s| s.metric).collect::<Vec<i32>>()),
        ),
        ("cause", "<u4", bytes_of(py, &ucol(&|s| s.cause))),
    ]
}

/// Threads the CPU twin steps a large batch with (one per core the process may use; the
/// maze uses fewer for small batches).
#[pyfunction]
fn cpu_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[pymodule]
fn _gpucur(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<RawEnv>()?;
    m.add_function(wrap_pyfunction!(reference_rollout, m)?)?;
    m.add("OBS_BYTES", OBS_BYTES)?;
    m.add_function(wrap_pyfunction!(cpu_threads, m)?)?;
    m.add("VERSION", gpucur::VERSION)?;
    Ok(())
}
