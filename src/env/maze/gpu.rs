//! The WGSL path of the maze: buffers, pipelines and dispatches. One agent step is two
//! dispatches in one compute pass: `step_main` (one thread per env) and `render_main` (one
//! 48-thread workgroup per env, 42 of them casting rays). Nothing is read back per step; the
//! host reads the summary ring only in `take_finished`.

use std::sync::Arc;

use super::tables;
use super::{MazeParams, MazeState, MazeView, RING_STEPS};
use crate::env::{DeviceEnv, EpisodeSummary, OBS_BYTES};
use crate::gpu::{Binding, GpuContext, Kernel};
use crate::{Error, Result};

const RNG: &str = include_str!("../../../shaders/common/rng.wgsl");
const IO: &str = include_str!("../../../shaders/common/io.wgsl");
const COMMON: &str = include_str!("../../../shaders/maze/common.wgsl");
const STEP: &str = include_str!("../../../shaders/maze/step.wgsl");
const RENDER: &str = include_str!("../../../shaders/maze/render.wgsl");

/// Threads per render workgroup (`@workgroup_size` of `render_main`): one workgroup per env,
/// 42 threads for the columns; 48 wastes fewer lanes than 64 (measured faster on lavapipe) and
/// fills the same two 32-lane warps on a GPU.
const RENDER_WG: u32 = 48;

/// Bytes before the ring's items (`count` and padding).
const RING_HEADER: u64 = 16;

/// The WGSL source of the step kernels (constants, RNG, IO, maze common, step).
pub fn step_source() -> String {
    crate::gpu::wgsl(&[&tables::wgsl_consts(), RNG, IO, COMMON, STEP])
}

/// The WGSL source of the render kernel.
pub fn render_source() -> String {
    crate::gpu::wgsl(&[&tables::wgsl_consts(), RNG, IO, COMMON, RENDER])
}

/// Device buffers and pipelines of one batch.
pub struct GpuMaze {
    ctx: Arc<GpuContext>,
    n: u32,
    params: MazeParams,
    params_buf: wgpu::Buffer,
    world: wgpu::Buffer,
    actions: wgpu::Buffer,
    states: wgpu::Buffer,
    views: wgpu::Buffer,
    rewards: wgpu::Buffer,
    terminated: wgpu::Buffer,
    truncated: wgpu::Buffer,
    ring: wgpu::Buffer,
    obs: wgpu::Buffer,
    final_obs: wgpu::Buffer,
    step_k: Kernel,
    reset_k: Kernel,
    render_k: Kernel,
    render_bg: wgpu::BindGroup,
    steps_since_take: u32,
}

fn check_size(ctx: &GpuContext, what: &str, bytes: u64) -> Result<()> {
    if bytes > ctx.max_binding() {
        return Err(Error::Gpu(format!(
            "the {what} buffer needs {bytes} bytes, more than this device's largest storage \
             binding ({} bytes): use fewer envs",
            ctx.max_binding()
        )));
    }
    Ok(())
}

impl GpuMaze {
    /// Buffers for `params.num_envs` envs and the world buffer `world`.
    pub fn new(ctx: Arc<GpuContext>, world: &[u32], params: &MazeParams) -> Result<GpuMaze> {
        let n = params.num_envs;
        let nn = n as u64;
        for (what, bytes) in [
            ("observation", nn * OBS_BYTES as u64),
            ("state", nn * std::mem::size_of::<MazeState>() as u64),
            (
                "summary ring",
                RING_HEADER
                    + params.ring_capacity as u64 * std::mem::size_of::<EpisodeSummary>() as u64,
            ),
        ] {
            check_size(&ctx, what, bytes)?;
        }
        let step_src = step_source();
        let render_src = render_source();
        let step_bindings = [
            Binding::Uniform,
            Binding::Read,
            Binding::Read,
            Binding::ReadWrite,
            Binding::ReadWrite,
            Binding::ReadWrite,
            Binding::ReadWrite,
            Binding::ReadWrite,
            Binding::ReadWrite,
        ];
        let step_k = Kernel::new(
            &ctx,
            "maze step",
            &step_src,
            "step_main",
            &step_bindings,
            64,
        );
        let reset_k = Kernel::new(
            &ctx,
            "maze reset",
            &step_src,
            "reset_main",
            &step_bindings,
            64,
        );
        let render_k = Kernel::new(
            &ctx,
            "maze render",
            &render_src,
            "render_main",
            &[
                Binding::Uniform,
                Binding::Read,
                Binding::Read,
                Binding::ReadWrite,
                Binding::ReadWrite,
            ],
            RENDER_WG,
        );
        let params_buf = ctx.uniform_init("maze params", bytemuck::bytes_of(params));
        let world_buf = ctx.storage_init("maze world", bytemuck::cast_slice(world));
        let actions = ctx.storage("maze actions", nn * 4);
        let states = ctx.storage("maze states", nn * std::mem::size_of::<MazeState>() as u64);
        let views = ctx.storage("maze views", nn * std::mem::size_of::<MazeView>() as u64);
        let rewards = ctx.storage("maze rewards", nn * 4);
        let terminated = ctx.storage("maze terminated", nn * 4);
        let truncated = ctx.storage("maze truncated", nn * 4);
        let ring = ctx.storage(
            "maze summaries",
            RING_HEADER
                + params.ring_capacity as u64 * std::mem::size_of::<EpisodeSummary>() as u64,
        );
        let obs = ctx.storage("maze obs", nn * OBS_BYTES as u64);
        let final_obs = ctx.storage("maze final obs", nn * OBS_BYTES as u64);
        let render_bg = render_k.bind(&ctx, &[&params_buf, &world_buf, &views, &obs, &final_obs]);
        Ok(GpuMaze {
            ctx,
            n,
            params: *params,
            params_buf,
            world: world_buf,
            actions,
            states,
            views,
            rewards,
            terminated,
            truncated,
            ring,
            obs,
            final_obs,
            step_k,
            reset_k,
            render_k,
            render_bg,
            steps_since_take: 0,
        })
    }

    fn step_group(&self, k: &Kernel, actions: wgpu::BufferBinding<'_>) -> wgpu::BindGroup {
        k.bind_resources(
            &self.ctx,
            &[
                self.params_buf.as_entire_binding(),
                self.world.as_entire_binding(),
                wgpu::BindingResource::Buffer(actions),
                self.states.as_entire_binding(),
                self.views.as_entire_binding(),
                self.rewards.as_entire_binding(),
                self.terminated.as_entire_binding(),
                self.truncated.as_entire_binding(),
                self.ring.as_entire_binding(),
            ],
        )
    }

    /// Start episode 0 of every env under `params.seed` (and clear the ring).
    pub fn reset(&mut self, params: &MazeParams) -> Result<()> {
        self.params = *params;
        self.ctx
            .write(&self.params_buf, 0, bytemuck::bytes_of(params));
        let bg = self.step_group(&self.reset_k, self.actions.as_entire_buffer_binding());
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.ring, 0, Some(RING_HEADER));
        enc.clear_buffer(&self.final_obs, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.reset_k.dispatch(&mut pass, &bg, self.n);
            self.render_k
                .dispatch(&mut pass, &self.render_bg, self.n * RENDER_WG);
        }
        self.ctx.queue.submit([enc.finish()]);
        self.steps_since_take = 0;
        Ok(())
    }

    /// Steps encoded since the ring was last read.
    pub fn steps_since_take(&self) -> u32 {
        self.steps_since_take
    }

    /// One step with host actions (uploaded into the internal actions buffer).
    pub fn step_host(&mut self, actions: &[u32]) -> Result<()> {
        self.ctx
            .write(&self.actions, 0, bytemuck::cast_slice(actions));
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        let actions_buf = self.actions.clone();
        self.encode_step(&mut enc, actions_buf.as_entire_buffer_binding())?;
        self.ctx.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Read and clear the summary ring.
    pub fn take_ring(&mut self) -> Result<Vec<EpisodeSummary>> {
        let head: Vec<u32> = self.ctx.read_pod(&self.ring, 0, 1)?;
        let count = head[0];
        self.steps_since_take = 0;
        if count == 0 {
            return Ok(Vec::new());
        }
        if count > self.params.ring_capacity {
            return Err(Error::Gpu(format!(
                "the maze summary ring overflowed ({count} episodes ended, room for {}): \
                 call take_finished at least every {RING_STEPS} steps",
                self.params.ring_capacity
            )));
        }
        let items: Vec<EpisodeSummary> =
            self.ctx.read_pod(&self.ring, RING_HEADER, count as usize)?;
        self.ctx.write(&self.ring, 0, &[0u8; 4]);
        Ok(items)
    }

    /// Observations.
    pub fn read_obs(&self) -> Result<Vec<u8>> {
        self.ctx
            .read(&self.obs, 0, self.n as u64 * OBS_BYTES as u64)
    }

    /// Per-env states.
    pub fn read_states(&self) -> Result<Vec<MazeState>> {
        self.ctx.read_pod(&self.states, 0, self.n as usize)
    }

    /// Per-env views of the last step.
    pub fn read_views(&self) -> Result<Vec<MazeView>> {
        self.ctx.read_pod(&self.views, 0, self.n as usize)
    }

    /// Rewards, terminated and truncated of the last step.
    pub fn read_step_outputs(&self) -> Result<(Vec<f32>, Vec<u32>, Vec<u32>)> {
        Ok((
            self.ctx.read_pod(&self.rewards, 0, self.n as usize)?,
            self.ctx.read_pod(&self.terminated, 0, self.n as usize)?,
            self.ctx.read_pod(&self.truncated, 0, self.n as usize)?,
        ))
    }

    /// The final observation of env `env`'s most recently finished episode.
    pub fn read_final(&self, env: usize) -> Result<Vec<u8>> {
        self.ctx
            .read(&self.final_obs, (env * OBS_BYTES) as u64, OBS_BYTES as u64)
    }
}

impl DeviceEnv for GpuMaze {
    fn ctx(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    fn encode_step(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        actions: wgpu::BufferBinding<'_>,
    ) -> Result<()> {
        if self.steps_since_take >= RING_STEPS {
            return Err(Error::Usage(format!(
                "maze: {RING_STEPS} steps encoded since the last take_finished; the summary \
                 ring could overflow (call take_finished first)"
            )));
        }
        let bg = self.step_group(&self.step_k, actions);
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            self.step_k.dispatch(&mut pass, &bg, self.n);
            self.render_k
                .dispatch(&mut pass, &self.render_bg, self.n * RENDER_WG);
        }
        self.steps_since_take += 1;
        Ok(())
    }

    fn obs_buffer(&self) -> &wgpu::Buffer {
        &self.obs
    }

    fn reward_buffer(&self) -> &wgpu::Buffer {
        &self.rewards
    }

    fn terminated_buffer(&self) -> &wgpu::Buffer {
        &self.terminated
    }

    fn truncated_buffer(&self) -> &wgpu::Buffer {
        &self.truncated
    }

    fn summary_capacity_steps(&self) -> u32 {
        RING_STEPS
    }
}

impl GpuMaze {
    /// Everything a checkpoint needs, read from the device (the ring must be drained first).
    pub fn snapshot(&self) -> Result<super::Snapshot> {
        let (rewards, terminated, truncated) = self.read_step_outputs()?;
        Ok(super::Snapshot {
            states: self.read_states()?,
            views: self.read_views()?,
            obs: self.read_obs()?,
            final_obs: self
                .ctx
                .read(&self.final_obs, 0, self.n as u64 * OBS_BYTES as u64)?,
            rewards,
            terminated,
            truncated,
        })
    }

    /// Put a snapshot back on the device (params as at the snapshot; the ring is cleared).
    pub fn restore(&mut self, params: &MazeParams, s: &super::Snapshot) -> Result<()> {
        self.params = *params;
        let c = &self.ctx;
        c.write(&self.params_buf, 0, bytemuck::bytes_of(params));
        c.write(&self.states, 0, bytemuck::cast_slice(&s.states));
        c.write(&self.views, 0, bytemuck::cast_slice(&s.views));
        c.write(&self.obs, 0, &s.obs);
        c.write(&self.final_obs, 0, &s.final_obs);
        c.write(&self.rewards, 0, bytemuck::cast_slice(&s.rewards));
        c.write(&self.terminated, 0, bytemuck::cast_slice(&s.terminated));
        c.write(&self.truncated, 0, bytemuck::cast_slice(&s.truncated));
        c.write(&self.ring, 0, &[0u8; 4]);
        self.steps_since_take = 0;
        c.wait()
    }
}
