//! The Doom-like maze (after ViZDoom's MyWayHome): Doom's player movement in 16.16 fixed
//! point on a grid of 16-unit cells, a raycast first-person view downscaled to 42×42 grey,
//! batched on the GPU (`shaders/maze/*.wgsl`) or on the CPU ([`cpu`], the line-for-line twin).
//!
//! - [`map`]: the map file format, its loader and the built-in maps.
//! - [`path`]: any-angle shortest paths for the player's box (layout checks).
//! - [`tables`]: the integer tables both paths read (sine, thrust, bilinear taps, light,
//!   textures, ...), uploaded once as the "world" buffer.
//! - [`cpu`]: the twin of the step and render shaders.
//! - [`gpu`]: buffers, pipelines and dispatches of the WGSL path.
//! - [`render`]: `gpucur render` pictures (agent-view frames and a top-down map).
//!
//! Semantics (per tic, as Doom): turn (1.758°/tic for the first 5 tics a turn is held, then
//! 3.516°), thrust 0.78125 along the heading, move x then y with the 32×32 box clamped to
//! the blocking wall, friction 0xE800/65536, stop below 1/16 unit/tic without thrust. Action
//! repeat (default 4) with rewards summed; goal at Chebyshev distance < 36 ⇒ +1 and
//! terminated; 2100 tics ⇒ truncated; auto-reset.

use std::borrow::Cow;
use std::path::Path;
use std::sync::Arc;

use crate::env::{EnvConfig, EnvKind, EnvSpec, EpisodeSummary, OBS_BYTES, StepView, VecEnv};
use crate::gpu::Backend;
use crate::{Error, Result};

pub mod cpu;
pub mod gpu;
pub mod map;
pub mod path;
pub mod render;
pub mod tables;

pub use map::MazeMap;

/// Action names, in action-index order.
pub const ACTIONS: [&str; 4] = ["NOOP", "MOVE_FORWARD", "TURN_RIGHT", "TURN_LEFT"];
/// Default action repeat (tics per agent step).
pub const DEFAULT_REPEAT: u32 = 4;
/// Default episode time limit in tics (ViZDoom's MyWayHome).
pub const DEFAULT_TIMEOUT: u32 = 2100;
/// Steps the device summary ring holds between two `take_finished` calls.
pub const RING_STEPS: u32 = 64;

/// Static parameters of a batch (the WGSL `MazeParams` uniform in `shaders/maze/common.wgsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MazeParams {
    /// Envs in the batch.
    pub num_envs: u32,
    /// Seed of the current `reset`.
    pub seed: u32,
    /// Tics per agent step.
    pub repeat: u32,
    /// Episode time limit in tics.
    pub timeout: u32,
    /// 1: extrinsic reward always 0 and the goal does not end episodes.
    pub no_reward: u32,
    /// 1: noise distractor on.
    pub noise: u32,
    /// Reward added every tic.
    pub living_penalty: f32,
    /// Bitmask of the areas that are rooms.
    pub room_mask: u32,
    /// Grid width.
    pub cols: u32,
    /// Grid height.
    pub rows: u32,
    /// World x of the grid's left edge, 16.16.
    pub origin_x: i32,
    /// World y of the grid's top edge, 16.16.
    pub origin_y: i32,
    /// Goal x, 16.16.
    pub goal_x: i32,
    /// Goal y, 16.16.
    pub goal_y: i32,
    /// Spots of the task.
    pub num_spots: u32,
    /// Task heading range start (units of 2^16 BAM).
    pub heading_lo: u32,
    /// Task heading range size (units of 2^16 BAM, 1..=65536).
    pub heading_n: u32,
    /// 1: the task sets the heading; 0: each spot's own heading.
    pub has_heading: u32,
    /// Word offset of the cells in the world buffer.
    pub off_cells: u32,
    /// Word offset of the task's spots.
    pub off_spots: u32,
    /// Word offset of the textures.
    pub off_tex: u32,
    /// Summary ring capacity (entries).
    pub ring_capacity: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Per-env state (WGSL `MazeState`). Positions and momentum are world 16.16 (x east, y north).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MazeState {
    /// World x, 16.16.
    pub x: i32,
    /// World y, 16.16.
    pub y: i32,
    /// Momentum x, 16.16 per tic.
    pub mom_x: i32,
    /// Momentum y, 16.16 per tic.
    pub mom_y: i32,
    /// Heading, binary angle (2^32 = 360°, 0 = east, anticlockwise).
    pub heading: u32,
    /// Tics a turn action has been held (Doom's turnheld).
    pub turn_held: u32,
    /// Tics into the episode.
    pub tic: u32,
    /// Episode number of this env since `reset`.
    pub episode: u32,
    /// Agent steps into the episode.
    pub length: u32,
    /// Return so far.
    pub ret: f32,
    /// Area the player's centre is in.
    pub area: u32,
    /// Bitmask of the areas visited this episode.
    pub visited: u32,
    /// 1 once the goal was reached.
    pub success: u32,
    /// Index of the spawn spot in the task's list.
    pub spot: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// What the render pass draws for one env after a step (WGSL `MazeView`): view A (pose before
/// the last tic) and B (after it) for the step frame, and the spawn view of a new episode.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MazeView {
    /// View A x.
    pub ax: i32,
    /// View A y.
    pub ay: i32,
    /// View A heading.
    pub ah: u32,
    /// View B x.
    pub bx: i32,
    /// View B y.
    pub by: i32,
    /// View B heading.
    pub bh: u32,
    /// 0 (reset: no step frame), 1 (only B) or 2 (max of A and B).
    pub nviews: u32,
    /// 1: a new episode starts (spawn view; the stack is cleared).
    pub spawn: u32,
    /// Spawn x.
    pub sx: i32,
    /// Spawn y.
    pub sy: i32,
    /// Spawn heading.
    pub sh: u32,
    /// Noise key of the step frame.
    pub key_frame: u32,
    /// Noise key of the spawn frame.
    pub key_spawn: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// One env's info in map units, decoded from its [`MazeState`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MazeInfo {
    /// World x.
    pub x: f64,
    /// World y.
    pub y: f64,
    /// Heading in degrees [0, 360), 0 = east, anticlockwise.
    pub heading_deg: f64,
    /// Area index the player is in.
    pub area: u32,
    /// Bitmask of areas visited this episode.
    pub visited: u32,
    /// Episode return so far.
    pub episode_return: f32,
    /// Agent steps into the episode.
    pub length: u32,
    /// Tics into the episode.
    pub tic: u32,
    /// Episode number.
    pub episode: u32,
    /// The goal was reached this episode.
    pub success: bool,
}

impl From<&MazeState> for MazeInfo {
    fn from(s: &MazeState) -> Self {
        MazeInfo {
            x: map::from_fixed(s.x),
            y: map::from_fixed(s.y),
            heading_deg: map::bam_to_degrees(s.heading),
            area: s.area,
            visited: s.visited,
            episode_return: s.ret,
            length: s.length,
            tic: s.tic,
            episode: s.episode,
            success: s.success != 0,
        }
    }
}

/// Decode [`VecEnv::state_bytes`] of a maze env into per-env states.
pub fn states_from_bytes(bytes: &[u8]) -> Result<Vec<MazeState>> {
    if bytes.len() % std::mem::size_of::<MazeState>() != 0 {
        return Err(Error::Usage(format!(
            "{} state bytes are not a whole number of {}-byte maze states",
            bytes.len(),
            std::mem::size_of::<MazeState>()
        )));
    }
    Ok(bytemuck::pod_collect_to_vec(bytes))
}

/// Decode [`VecEnv::state_bytes`] of a maze env into infos.
pub fn infos_from_bytes(bytes: &[u8]) -> Result<Vec<MazeInfo>> {
    Ok(states_from_bytes(bytes)?
        .iter()
        .map(MazeInfo::from)
        .collect())
}

/// A map, a task and the settings, resolved and checked.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The map.
    pub map: Arc<MazeMap>,
    /// The task's index in `map.tasks`.
    pub task: usize,
    /// Params (seed 0, `num_envs` 0 until an env is built).
    pub params: MazeParams,
    /// The world buffer.
    pub world: Arc<Vec<u32>>,
}

impl Setup {
    /// Resolve `cfg` (map, task, repeat, timeout, rewards, noise).
    pub fn new(cfg: &EnvConfig) -> Result<Setup> {
        if cfg.kind != EnvKind::Maze {
            return Err(Error::config(format!(
                "maze setup for a {} config",
                cfg.kind
            )));
        }
        let defaults = EnvConfig::default();
        if cfg.level != defaults.level {
            return Err(Error::config(format!(
                "--level {:?} applies to the platformer, not the maze",
                cfg.level
            )));
        }
        if cfg.reward != defaults.reward {
            return Err(Error::config(format!(
                "--reward {:?} applies to the platformer, not the maze",
                cfg.reward
            )));
        }
        let repeat = cfg.action_repeat.unwrap_or(DEFAULT_REPEAT);
        if repeat == 0 {
            return Err(Error::config("action repeat must be at least 1"));
        }
        let timeout = cfg.timeout_tics.unwrap_or(DEFAULT_TIMEOUT);
        if timeout == 0 {
            return Err(Error::config(
                "the episode time limit must be at least 1 tic",
            ));
        }
        if !cfg.living_penalty.is_finite() {
            return Err(Error::config(format!(
                "living penalty {} is not a finite number",
                cfg.living_penalty
            )));
        }
        let map = Arc::new(MazeMap::load(&cfg.map)?);
        let task_idx = map
            .tasks
            .iter()
            .position(|t| t.name == cfg.task)
            .ok_or_else(|| map.task(&cfg.task).unwrap_err())?;
        let task = &map.tasks[task_idx];
        let (world, layout) = tables::build_world(&map, &task.spots);
        let (heading_lo, heading_n) = task.heading.unwrap_or((0, 1));
        let params = MazeParams {
            num_envs: 0,
            seed: 0,
            repeat,
            timeout,
            no_reward: cfg.no_reward as u32,
            noise: cfg.noise as u32,
            living_penalty: cfg.living_penalty,
            room_mask: map.room_mask(),
            cols: map.cols as u32,
            rows: map.rows as u32,
            origin_x: map.origin_x << 16,
            origin_y: map.origin_y << 16,
            goal_x: map.goal.0,
            goal_y: map.goal.1,
            num_spots: layout.num_spots,
            heading_lo,
            heading_n,
            has_heading: task.heading.is_some() as u32,
            off_cells: layout.off_cells,
            off_spots: layout.off_spots,
            off_tex: layout.off_tex,
            ring_capacity: 0,
            _pad0: 0,
            _pad1: 0,
        };
        Ok(Setup {
            map,
            task: task_idx,
            params,
            world: Arc::new(world),
        })
    }
}

/// The complete per-env arrays of a batch (both paths hold the same ones), for checkpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Per-env states.
    pub states: Vec<MazeState>,
    /// Per-env views of the last step.
    pub views: Vec<MazeView>,
    /// Observations.
    pub obs: Vec<u8>,
    /// Final observations.
    pub final_obs: Vec<u8>,
    /// Rewards of the last step.
    pub rewards: Vec<f32>,
    /// Terminated flags of the last step.
    pub terminated: Vec<u32>,
    /// Truncated flags of the last step.
    pub truncated: Vec<u32>,
}

enum Imp {
    Cpu(Box<cpu::CpuMaze>),
    Gpu(Box<gpu::GpuMaze>),
}

/// A batch of maze envs on either path.
pub struct MazeEnv {
    spec: EnvSpec,
    setup: Setup,
    params: MazeParams,
    imp: Imp,
    /// Summaries drained from the device ring by `step` before it could overflow.
    pending: Vec<EpisodeSummary>,
    reset_done: bool,
}

impl MazeEnv {
    /// Build `num_envs` envs of `cfg` on `backend` (call [`VecEnv::reset`] before stepping).
    pub fn new(cfg: &EnvConfig, backend: &Backend, num_envs: usize) -> Result<MazeEnv> {
        MazeEnv::build(cfg, backend, num_envs, None)
    }

    /// [`MazeEnv::new`] on the WGSL path in render shape `shape` (the default is the shape
    /// for the adapter, [`gpu::RenderShape::for_adapter`]; every shape gives the same bytes).
    pub fn with_render_shape(
        cfg: &EnvConfig,
        ctx: Arc<crate::gpu::GpuContext>,
        num_envs: usize,
        shape: gpu::RenderShape,
    ) -> Result<MazeEnv> {
        MazeEnv::build(cfg, &Backend::Wgpu(ctx), num_envs, Some(shape))
    }

    fn build(
        cfg: &EnvConfig,
        backend: &Backend,
        num_envs: usize,
        shape: Option<gpu::RenderShape>,
    ) -> Result<MazeEnv> {
        if num_envs == 0 {
            return Err(Error::config("the number of envs must be at least 1"));
        }
        let setup = Setup::new(cfg)?;
        let mut params = setup.params;
        params.num_envs = u32::try_from(num_envs)
            .map_err(|_| Error::config(format!("{num_envs} envs is too many")))?;
        params.ring_capacity = params.num_envs.saturating_mul(RING_STEPS);
        let imp = match backend {
            Backend::Cpu => Imp::Cpu(Box::new(cpu::CpuMaze::new(num_envs))),
            Backend::Wgpu(ctx) => Imp::Gpu(Box::new(gpu::GpuMaze::with_shape(
                ctx.clone(),
                &setup.world,
                &params,
                shape.unwrap_or_else(|| gpu::RenderShape::for_adapter(ctx)),
            )?)),
        };
        Ok(MazeEnv {
            spec: EnvSpec {
                kind: EnvKind::Maze,
                num_envs,
                num_actions: ACTIONS.len(),
                action_names: ACTIONS.to_vec(),
                action_repeat: params.repeat,
                max_episode_tics: params.timeout,
            },
            setup,
            params,
            imp,
            pending: Vec::new(),
            reset_done: false,
        })
    }

    /// The render shape of the WGSL path (`None` on the CPU path).
    pub fn render_shape(&self) -> Option<gpu::RenderShape> {
        match &self.imp {
            Imp::Gpu(g) => Some(g.shape()),
            Imp::Cpu(_) => None,
        }
    }

    /// The map.
    pub fn map(&self) -> &MazeMap {
        &self.setup.map
    }

    /// The task.
    pub fn task(&self) -> &map::Task {
        &self.setup.map.tasks[self.setup.task]
    }

    /// The params in force.
    pub fn params(&self) -> &MazeParams {
        &self.params
    }

    /// The world buffer (tables, cells, spots, textures).
    pub fn world(&self) -> &[u32] {
        &self.setup.world
    }

    /// Per-env states (a device read on the WGSL path).
    pub fn states(&mut self) -> Result<Vec<MazeState>> {
        match &mut self.imp {
            Imp::Cpu(c) => Ok(c.state.clone()),
            Imp::Gpu(g) => g.read_states(),
        }
    }

    /// Per-env infos (a device read on the WGSL path).
    pub fn infos(&mut self) -> Result<Vec<MazeInfo>> {
        Ok(self.states()?.iter().map(MazeInfo::from).collect())
    }

    fn check_reset(&self) -> Result<()> {
        if self.reset_done {
            Ok(())
        } else {
            Err(Error::Usage(
                "maze env: call reset(seed) before step".into(),
            ))
        }
    }
}

impl VecEnv for MazeEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u32) -> Result<()> {
        self.params.seed = seed;
        self.pending.clear();
        let params = self.params;
        let world = self.setup.world.clone();
        match &mut self.imp {
            Imp::Cpu(c) => {
                c.reset(cpu::World::new(&world, &params));
            }
            Imp::Gpu(g) => g.reset(&params)?,
        }
        self.reset_done = true;
        Ok(())
    }

    fn step(&mut self, actions: &[u32]) -> Result<()> {
        self.check_reset()?;
        crate::env::check_actions(&self.spec, actions)?;
        if let Imp::Gpu(g) = &mut self.imp {
            if g.steps_since_take() >= RING_STEPS {
                // Drain before the ring could overflow; take_finished returns these too.
                let got = g.take_ring()?;
                self.pending.extend(got);
            }
            g.step_host(actions)?;
            return Ok(());
        }
        let params = self.params;
        let world = self.setup.world.clone();
        if let Imp::Cpu(c) = &mut self.imp {
            c.step(cpu::World::new(&world, &params), actions);
        }
        Ok(())
    }

    fn observations(&mut self) -> Result<Cow<'_, [u8]>> {
        match &mut self.imp {
            Imp::Cpu(c) => Ok(Cow::Borrowed(&c.obs)),
            Imp::Gpu(g) => Ok(Cow::Owned(g.read_obs()?)),
        }
    }

    fn step_view(&mut self) -> Result<StepView<'_>> {
        match &mut self.imp {
            Imp::Cpu(c) => Ok(StepView {
                rewards: Cow::Borrowed(&c.rewards),
                terminated: Cow::Borrowed(&c.terminated),
                truncated: Cow::Borrowed(&c.truncated),
            }),
            Imp::Gpu(g) => {
                let (r, te, tr) = g.read_step_outputs()?;
                Ok(StepView {
                    rewards: Cow::Owned(r),
                    terminated: Cow::Owned(te),
                    truncated: Cow::Owned(tr),
                })
            }
        }
    }

    fn take_finished(&mut self) -> Result<Vec<EpisodeSummary>> {
        let mut out = std::mem::take(&mut self.pending);
        match &mut self.imp {
            Imp::Cpu(c) => out.append(&mut c.ring),
            Imp::Gpu(g) => out.extend(g.take_ring()?),
        }
        out.sort_by_key(|s| (s.env, s.episode));
        Ok(out)
    }

    fn final_observation(&mut self, env: usize) -> Result<Vec<u8>> {
        if env >= self.spec.num_envs {
            return Err(Error::Usage(format!(
                "final_observation: env {env} is out of range ({} envs)",
                self.spec.num_envs
            )));
        }
        match &mut self.imp {
            Imp::Cpu(c) => Ok(c.final_obs[env * OBS_BYTES..(env + 1) * OBS_BYTES].to_vec()),
            Imp::Gpu(g) => g.read_final(env),
        }
    }

    fn state_bytes(&mut self) -> Result<Vec<u8>> {
        Ok(bytemuck::cast_slice(&self.states()?).to_vec())
    }

    fn save_state(&mut self) -> Result<Vec<u8>> {
        self.check_reset()?;
        // Drain the ring into `pending` so the snapshot holds every unread summary.
        if let Imp::Gpu(g) = &mut self.imp {
            let got = g.take_ring()?;
            self.pending.extend(got);
        }
        let snap = match &mut self.imp {
            Imp::Cpu(c) => {
                self.pending.append(&mut c.ring);
                Snapshot {
                    states: c.state.clone(),
                    views: c.views.clone(),
                    obs: c.obs.clone(),
                    final_obs: c.final_obs.clone(),
                    rewards: c.rewards.clone(),
                    terminated: c.terminated.clone(),
                    truncated: c.truncated.clone(),
                }
            }
            Imp::Gpu(g) => g.snapshot()?,
        };
        Ok(crate::env::snapshot::EnvSnapshot {
            kind: EnvKind::Maze,
            params: bytemuck::bytes_of(&self.params).to_vec(),
            states: bytemuck::cast_slice(&snap.states).to_vec(),
            extra: bytemuck::cast_slice(&snap.views).to_vec(),
            obs: snap.obs,
            final_obs: snap.final_obs,
            rewards: snap.rewards,
            terminated: snap.terminated,
            truncated: snap.truncated,
            pending: self.pending.clone(),
        }
        .to_bytes())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let e = crate::env::snapshot::EnvSnapshot::from_bytes(
            bytes,
            EnvKind::Maze,
            self.spec.num_envs,
            bytemuck::bytes_of(&self.params),
            std::mem::offset_of!(MazeParams, seed),
            std::mem::size_of::<MazeState>(),
            std::mem::size_of::<MazeView>(),
        )?;
        let params: MazeParams = bytemuck::pod_read_unaligned(&e.params);
        let snap = Snapshot {
            states: bytemuck::pod_collect_to_vec(&e.states),
            views: bytemuck::pod_collect_to_vec(&e.extra),
            obs: e.obs,
            final_obs: e.final_obs,
            rewards: e.rewards,
            terminated: e.terminated,
            truncated: e.truncated,
        };
        self.pending = e.pending;
        self.params = params;
        let world = self.setup.world.clone();
        match &mut self.imp {
            Imp::Cpu(cm) => {
                cm.load_world(cpu::World::new(&world, &params));
                cm.state = snap.states;
                cm.views = snap.views;
                cm.obs = snap.obs;
                cm.final_obs = snap.final_obs;
                cm.rewards = snap.rewards;
                cm.terminated = snap.terminated;
                cm.truncated = snap.truncated;
                cm.ring.clear();
            }
            Imp::Gpu(g) => g.restore(&params, &snap)?,
        }
        self.reset_done = true;
        Ok(())
    }

    fn as_device(&mut self) -> Option<&mut dyn crate::env::DeviceEnv> {
        match &mut self.imp {
            Imp::Gpu(g) => Some(g.as_mut()),
            Imp::Cpu(_) => None,
        }
    }
}

/// Build the maze env (boxed for the trait).
pub fn make(cfg: &EnvConfig, backend: &Backend, num_envs: usize) -> Result<Box<dyn VecEnv>> {
    Ok(Box::new(MazeEnv::new(cfg, backend, num_envs)?))
}

/// Run env 0 of `cfg` for `steps` agent steps under random actions from `seed` and write a
/// PNG: a grid of agent-view frames and a top-down map with the trajectory.
pub fn render_episode(
    cfg: &EnvConfig,
    backend: &Backend,
    seed: u32,
    steps: usize,
    out: &Path,
) -> Result<()> {
    render::render_episode(cfg, backend, seed, steps, out)
}
