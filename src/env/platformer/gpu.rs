//! The platformer on wgpu: buffers, the three pipelines (`reset_main`, `step_main`,
//! `render_main`) and the summary ring. One agent step is one compute pass with two
//! dispatches: step (one thread per env) then render (one thread per env and pair of rows).

use std::borrow::Cow;
use std::sync::Arc;

use super::*;
use crate::env::{DeviceEnv, EpisodeSummary, OBS_BYTES, StepView, VecEnv};
use crate::gpu::{Binding, GpuContext, Kernel};

const RNG_WGSL: &str = include_str!("../../../shaders/common/rng.wgsl");
const IO_WGSL: &str = include_str!("../../../shaders/common/io.wgsl");

/// The full source of the step module.
pub fn step_source() -> String {
    crate::gpu::wgsl(&[RNG_WGSL, IO_WGSL, TYPES_WGSL, STEP_WGSL])
}

/// The full source of the render module.
pub fn render_source() -> String {
    crate::gpu::wgsl(&[TYPES_WGSL, RENDER_WGSL])
}

// The params are a read-only storage buffer, not a uniform: lavapipe (Mesa 22.3) inlines
// uniform values into the shader and re-specialises it at every dispatch, which cost ~10 ms per
// step whatever the batch size.
const STEP_BINDINGS: [Binding; 9] = [
    Binding::Read,      // params
    Binding::ReadWrite, // states
    Binding::Read,      // actions
    Binding::Read,      // level
    Binding::ReadWrite, // rewards
    Binding::ReadWrite, // terminated
    Binding::ReadWrite, // truncated
    Binding::ReadWrite, // summaries
    Binding::ReadWrite, // counter
];

const RENDER_BINDINGS: [Binding; 8] = [
    Binding::Read,      // params
    Binding::Read,      // states
    Binding::Read,      // level
    Binding::Read,      // gfx
    Binding::Read,      // terminated
    Binding::Read,      // truncated
    Binding::ReadWrite, // obs
    Binding::ReadWrite, // final_obs
];

/// The platformer on the shared wgpu device.
pub struct GpuPlatformer {
    ctx: Arc<GpuContext>,
    prepared: Prepared,
    spec: EnvSpec,
    params: wgpu::Buffer,
    states: wgpu::Buffer,
    level: wgpu::Buffer,
    /// Bound in `render_bg`; kept with the env.
    #[allow(dead_code)]
    gfx: wgpu::Buffer,
    actions: wgpu::Buffer,
    rewards: wgpu::Buffer,
    terminated: wgpu::Buffer,
    truncated: wgpu::Buffer,
    summaries: wgpu::Buffer,
    counter: wgpu::Buffer,
    obs: wgpu::Buffer,
    final_obs: wgpu::Buffer,
    reset_k: Kernel,
    step_k: Kernel,
    render_k: Kernel,
    render_bg: wgpu::BindGroup,
    host_step_bg: wgpu::BindGroup,
    /// Steps encoded since the ring was last drained.
    pending_steps: u32,
    /// Summaries drained from the ring by host-action steps, not yet taken.
    drained: Vec<EpisodeSummary>,
}

impl GpuPlatformer {
    /// Buffers and pipelines for `prepared` on `ctx` (call `reset` before stepping).
    pub fn new(ctx: Arc<GpuContext>, prepared: Prepared) -> Result<Self> {
        let n = prepared.params.num_envs as u64;
        let state_size = std::mem::size_of::<PlatState>() as u64;
        let obs_size = n * OBS_BYTES as u64;
        let ring =
            prepared.params.summary_cap as u64 * std::mem::size_of::<EpisodeSummary>() as u64;
        for (what, size) in [
            ("the state buffer", 2 * n * state_size),
            ("the observation buffer", obs_size),
            ("the summary ring", ring),
        ] {
            if size > ctx.max_binding() {
                return Err(Error::config(format!(
                    "{n} platformer envs need {size} bytes for {what}, more than this device \
                     binds ({} bytes); use fewer envs",
                    ctx.max_binding()
                )));
            }
        }
        let step_src = step_source();
        let render_src = render_source();
        let reset_k = Kernel::new(
            &ctx,
            "platformer reset",
            &step_src,
            "reset_main",
            &STEP_BINDINGS,
            64,
        );
        let step_k = Kernel::new(
            &ctx,
            "platformer step",
            &step_src,
            "step_main",
            &STEP_BINDINGS,
            64,
        );
        let render_k = Kernel::new(
            &ctx,
            "platformer render",
            &render_src,
            "render_main",
            &RENDER_BINDINGS,
            64,
        );
        let params = ctx.storage_init("platformer params", bytemuck::bytes_of(&prepared.params));
        let states = ctx.storage("platformer states", 2 * n * state_size);
        let level = ctx.storage_init(
            "platformer level",
            bytemuck::cast_slice(&prepared.level_words),
        );
        let gfx = ctx.storage_init("platformer gfx", bytemuck::cast_slice(&prepared.gfx_words));
        let actions = ctx.storage("platformer actions", n * 4);
        let rewards = ctx.storage("platformer rewards", n * 4);
        let terminated = ctx.storage("platformer terminated", n * 4);
        let truncated = ctx.storage("platformer truncated", n * 4);
        let summaries = ctx.storage("platformer summaries", ring);
        let counter = ctx.storage("platformer summary counter", 4);
        let obs = ctx.storage("platformer obs", obs_size);
        let final_obs = ctx.storage("platformer final obs", obs_size);
        let render_bg = render_k.bind(
            &ctx,
            &[
                &params,
                &states,
                &level,
                &gfx,
                &terminated,
                &truncated,
                &obs,
                &final_obs,
            ],
        );
        let host_step_bg = step_k.bind(
            &ctx,
            &[
                &params,
                &states,
                &actions,
                &level,
                &rewards,
                &terminated,
                &truncated,
                &summaries,
                &counter,
            ],
        );
        let spec = spec(&prepared);
        Ok(GpuPlatformer {
            ctx,
            prepared,
            spec,
            params,
            states,
            level,
            gfx,
            actions,
            rewards,
            terminated,
            truncated,
            summaries,
            counter,
            obs,
            final_obs,
            reset_k,
            step_k,
            render_k,
            render_bg,
            host_step_bg,
            pending_steps: 0,
            drained: Vec::new(),
        })
    }

    fn n(&self) -> u32 {
        self.prepared.params.num_envs
    }

    fn encode_with(&mut self, encoder: &mut wgpu::CommandEncoder, step_bg: &wgpu::BindGroup) {
        let n = self.n();
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("platformer step"),
            timestamp_writes: None,
        });
        self.step_k.dispatch(&mut pass, step_bg, n);
        self.render_k
            .dispatch(&mut pass, &self.render_bg, n * PAIRS);
    }

    /// Read the ring's summaries into `drained` and empty it.
    fn drain(&mut self) -> Result<()> {
        let count = self.ctx.read_pod::<u32>(&self.counter, 0, 1)?[0];
        let cap = self.prepared.params.summary_cap;
        if count > cap {
            return Err(Error::Gpu(format!(
                "platformer summary ring overflowed ({count} episodes ended, room for {cap})"
            )));
        }
        if count > 0 {
            let v: Vec<EpisodeSummary> = self.ctx.read_pod(&self.summaries, 0, count as usize)?;
            self.drained.extend(v);
        }
        self.ctx.write(&self.counter, 0, &[0u8; 4]);
        self.pending_steps = 0;
        Ok(())
    }
}

impl VecEnv for GpuPlatformer {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u32) -> Result<()> {
        self.prepared.params.seed = seed;
        self.ctx
            .write(&self.params, 0, bytemuck::bytes_of(&self.prepared.params));
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.obs, 0, None);
        enc.clear_buffer(&self.final_obs, 0, None);
        enc.clear_buffer(&self.states, 0, None);
        enc.clear_buffer(&self.counter, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("platformer reset"),
                timestamp_writes: None,
            });
            self.reset_k
                .dispatch(&mut pass, &self.host_step_bg, self.n());
            self.render_k
                .dispatch(&mut pass, &self.render_bg, self.n() * PAIRS);
        }
        self.ctx.queue.submit([enc.finish()]);
        self.pending_steps = 0;
        self.drained.clear();
        Ok(())
    }

    fn step(&mut self, actions: &[u32]) -> Result<()> {
        crate::env::check_actions(&self.spec, actions)?;
        if self.pending_steps >= SUMMARY_STEPS {
            self.drain()?;
        }
        self.ctx
            .write(&self.actions, 0, bytemuck::cast_slice(actions));
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        let bg = self.host_step_bg.clone();
        self.encode_with(&mut enc, &bg);
        self.ctx.queue.submit([enc.finish()]);
        self.pending_steps += 1;
        Ok(())
    }

    fn observations(&mut self) -> Result<Cow<'_, [u8]>> {
        let n = self.n() as u64;
        Ok(Cow::Owned(self.ctx.read(
            &self.obs,
            0,
            n * OBS_BYTES as u64,
        )?))
    }

    fn step_view(&mut self) -> Result<StepView<'_>> {
        let n = self.n() as usize;
        Ok(StepView {
            rewards: Cow::Owned(self.ctx.read_pod(&self.rewards, 0, n)?),
            terminated: Cow::Owned(self.ctx.read_pod(&self.terminated, 0, n)?),
            truncated: Cow::Owned(self.ctx.read_pod(&self.truncated, 0, n)?),
        })
    }

    fn take_finished(&mut self) -> Result<Vec<EpisodeSummary>> {
        self.drain()?;
        let mut v = std::mem::take(&mut self.drained);
        v.sort_by_key(|s| (s.env, s.episode));
        Ok(v)
    }

    fn final_observation(&mut self, env: usize) -> Result<Vec<u8>> {
        if env >= self.n() as usize {
            return Err(Error::Usage(format!(
                "final_observation: env {env} is out of range ({} envs)",
                self.n()
            )));
        }
        self.ctx
            .read(&self.final_obs, (env * OBS_BYTES) as u64, OBS_BYTES as u64)
    }

    fn state_bytes(&mut self) -> Result<Vec<u8>> {
        let size = std::mem::size_of::<PlatState>() as u64;
        self.ctx.read(&self.states, 0, self.n() as u64 * size)
    }

    fn save_state(&mut self) -> Result<Vec<u8>> {
        self.drain()?;
        let n = self.n() as usize;
        let c = &self.ctx;
        Ok(crate::env::snapshot::EnvSnapshot {
            kind: crate::env::EnvKind::Platformer,
            params: bytemuck::bytes_of(&self.prepared.params).to_vec(),
            states: c.read(
                &self.states,
                0,
                (2 * n * std::mem::size_of::<PlatState>()) as u64,
            )?,
            extra: Vec::new(),
            obs: c.read(&self.obs, 0, (n * OBS_BYTES) as u64)?,
            final_obs: c.read(&self.final_obs, 0, (n * OBS_BYTES) as u64)?,
            rewards: c.read_pod(&self.rewards, 0, n)?,
            terminated: c.read_pod(&self.terminated, 0, n)?,
            truncated: c.read_pod(&self.truncated, 0, n)?,
            pending: self.drained.clone(),
        }
        .to_bytes())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let n = self.n() as usize;
        let e = crate::env::snapshot::EnvSnapshot::from_bytes(
            bytes,
            crate::env::EnvKind::Platformer,
            n,
            bytemuck::bytes_of(&self.prepared.params),
            std::mem::offset_of!(PlatParams, seed),
            2 * std::mem::size_of::<PlatState>(),
            0,
        )?;
        self.prepared.params = bytemuck::pod_read_unaligned(&e.params);
        let c = &self.ctx;
        c.write(&self.params, 0, &e.params);
        c.write(&self.states, 0, &e.states);
        c.write(&self.obs, 0, &e.obs);
        c.write(&self.final_obs, 0, &e.final_obs);
        c.write(&self.rewards, 0, bytemuck::cast_slice(&e.rewards));
        c.write(&self.terminated, 0, bytemuck::cast_slice(&e.terminated));
        c.write(&self.truncated, 0, bytemuck::cast_slice(&e.truncated));
        c.write(&self.counter, 0, &[0u8; 4]);
        self.pending_steps = 0;
        self.drained = e.pending;
        c.wait()
    }

    fn as_device(&mut self) -> Option<&mut dyn DeviceEnv> {
        Some(self)
    }
}

impl DeviceEnv for GpuPlatformer {
    fn ctx(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    fn encode_step(
        &mut self,
        encoder: &mut wgpu::CommandEncoder,
        actions: wgpu::BufferBinding<'_>,
    ) -> Result<()> {
        if self.pending_steps >= SUMMARY_STEPS {
            return Err(Error::Usage(format!(
                "platformer: {SUMMARY_STEPS} steps encoded since the last take_finished; the \
                 summary ring is full (call take_finished at least every {SUMMARY_STEPS} steps)"
            )));
        }
        let need = self.n() as u64 * 4;
        let have = actions
            .size
            .map(|s| s.get())
            .unwrap_or_else(|| actions.buffer.size().saturating_sub(actions.offset));
        if have < need {
            return Err(Error::Usage(format!(
                "platformer encode_step: the action binding has {have} bytes, {need} needed \
                 ({} envs × 4)",
                self.n()
            )));
        }
        let bg = self.step_k.bind_resources(
            &self.ctx,
            &[
                self.params.as_entire_binding(),
                self.states.as_entire_binding(),
                wgpu::BindingResource::Buffer(actions),
                self.level.as_entire_binding(),
                self.rewards.as_entire_binding(),
                self.terminated.as_entire_binding(),
                self.truncated.as_entire_binding(),
                self.summaries.as_entire_binding(),
                self.counter.as_entire_binding(),
            ],
        );
        self.encode_with(encoder, &bg);
        self.pending_steps += 1;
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
        SUMMARY_STEPS
    }
}
