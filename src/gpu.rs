//! The one wgpu instance / adapter / device / queue of the process, shared by the env shaders
//! and (through [`GpuContext::burn_device`]) by burn's wgpu backend, plus the few helpers every
//! compute pass needs: buffers, explicit bind-group layouts, pipelines, and counted read-backs.
//!
//! Backend choice ([`BackendChoice`]):
//! - `auto`: a hardware GPU if the machine has one, else lavapipe (Mesa's software Vulkan), else
//!   the CPU path. Commands that train choose the CPU path over lavapipe (see
//!   [`Backend::resolve`]'s `allow_software`), since the burn CPU backend is much faster there.
//! - `wgpu`: any wgpu adapter, hardware or software; an error if there is none.
//! - `cpu`: the Rust twins of the shaders and burn's Flex backend.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use crate::error::{Error, Result};

/// Which compute path to run on.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A hardware GPU if present, else lavapipe (for env work) or the CPU (for training).
    Auto,
    /// wgpu on whatever adapter exists (hardware or lavapipe); error if none.
    Wgpu,
    /// The CPU twins and burn's Flex backend.
    Cpu,
}

impl std::fmt::Display for BackendChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BackendChoice::Auto => "auto",
            BackendChoice::Wgpu => "wgpu",
            BackendChoice::Cpu => "cpu",
        })
    }
}

/// A resolved backend.
#[derive(Clone)]
pub enum Backend {
    /// CPU twins + burn Flex.
    Cpu,
    /// wgpu compute on the shared device.
    Wgpu(Arc<GpuContext>),
}

impl std::fmt::Debug for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Backend::Cpu => f.write_str("Backend::Cpu"),
            Backend::Wgpu(ctx) => write!(f, "Backend::Wgpu({})", ctx.describe()),
        }
    }
}

impl Backend {
    /// Resolve a choice. With `allow_software == false`, `auto` skips lavapipe and other
    /// software adapters and falls back to the CPU path; an explicit `wgpu` always accepts them.
    pub fn resolve(choice: BackendChoice, allow_software: bool) -> Result<Backend> {
        match choice {
            BackendChoice::Cpu => Ok(Backend::Cpu),
            BackendChoice::Wgpu => Ok(Backend::Wgpu(GpuContext::shared()?)),
            BackendChoice::Auto => match GpuContext::shared() {
                Ok(ctx) if allow_software || !ctx.is_software() => Ok(Backend::Wgpu(ctx)),
                _ => Ok(Backend::Cpu),
            },
        }
    }

    /// [`Backend::resolve`], and for `auto` one line saying what it picked and why (`None`
    /// for an explicit choice).
    pub fn resolve_explained(
        choice: BackendChoice,
        allow_software: bool,
    ) -> Result<(Backend, Option<String>)> {
        if choice != BackendChoice::Auto {
            return Ok((Backend::resolve(choice, allow_software)?, None));
        }
        let (backend, why) = match GpuContext::shared() {
            Ok(ctx) if allow_software || !ctx.is_software() => (Backend::Wgpu(ctx), String::new()),
            Ok(ctx) => (
                Backend::Cpu,
                format!(
                    " ({} is a software adapter; the CPU path trains faster; --backend wgpu \
                     uses it anyway)",
                    ctx.info.name
                ),
            ),
            Err(e) => (Backend::Cpu, format!(" ({e})")),
        };
        let line = format!("backend: auto picked {}{why}", backend.describe());
        Ok((backend, Some(line)))
    }

    /// `"cpu"` or `"wgpu"`.
    pub fn name(&self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Wgpu(_) => "wgpu",
        }
    }

    /// The adapter's description, or `"cpu"`.
    pub fn describe(&self) -> String {
        match self {
            Backend::Cpu => "cpu (Rust twins, burn Flex)".to_string(),
            Backend::Wgpu(ctx) => ctx.describe(),
        }
    }
}

/// Keep Vulkan's implicit layers from writing to stderr while adapters are probed.
///
/// Mesa's device-selection layer (`VK_LAYER_MESA_device_select`, loaded into every Vulkan
/// instance) connects to the Wayland display to find the default GPU and, where there is none
/// (no `XDG_RUNTIME_DIR`: servers, containers, CI), libwayland prints `error: XDG_RUNTIME_DIR
/// is invalid or not set in the environment.` once per instance. gpucur ranks adapters itself
/// ([`GpuContext::shared`], `GPUCUR_ADAPTER`), so the layer has nothing to add: this sets the
/// layer's own off switch, `NODEVICE_SELECT=1`, unless the user configured the layer
/// (`NODEVICE_SELECT`, `MESA_VK_DEVICE_SELECT` or `DRI_PRIME` set).
///
/// # Safety
/// It sets an environment variable: call it before any other thread runs (first thing in
/// `main`), as [`std::env::set_var`] requires.
pub unsafe fn quiet_vulkan_layers() {
    let configured = ["NODEVICE_SELECT", "MESA_VK_DEVICE_SELECT", "DRI_PRIME"]
        .iter()
        .any(|v| std::env::var_os(v).is_some());
    if !configured {
        // SAFETY: the caller guarantees no other thread runs (see the function's contract).
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
}

/// The process-wide wgpu device and queue.
pub struct GpuContext {
    /// The instance the adapter came from.
    pub instance: wgpu::Instance,
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// The logical device (shared with burn).
    pub device: wgpu::Device,
    /// The queue (shared with burn).
    pub queue: wgpu::Queue,
    /// Adapter information.
    pub info: wgpu::AdapterInfo,
    host_reads: AtomicU64,
    host_read_bytes: AtomicU64,
    burn: Mutex<Option<burn::tensor::Device>>,
}

thread_local! {
    /// Device→host reads made by this thread: (count, bytes).
    static THREAD_READS: std::cell::Cell<(u64, u64)> = const { std::cell::Cell::new((0, 0)) };
}

static SHARED: OnceLock<std::result::Result<Arc<GpuContext>, String>> = OnceLock::new();

fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

impl GpuContext {
    /// The shared context, created on first use: the best adapter (discrete, integrated,
    /// virtual, other, then software such as lavapipe). `GPUCUR_ADAPTER=<substring>` picks an
    /// adapter by name instead.
    pub fn shared() -> Result<Arc<GpuContext>> {
        SHARED
            .get_or_init(|| pollster::block_on(Self::create()).map(Arc::new))
            .clone()
            .map_err(Error::Gpu)
    }

    async fn create() -> std::result::Result<GpuContext, String> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let mut adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
        if adapters.is_empty() {
            return Err(
                "no wgpu adapter found (no GPU, and no software Vulkan driver: install \
                        Debian's mesa-vulkan-drivers and libvulkan1 for lavapipe)"
                    .to_string(),
            );
        }
        let wanted = std::env::var("GPUCUR_ADAPTER").ok();
        adapters.sort_by_key(|a| rank(a.get_info().device_type));
        let adapter = match &wanted {
            Some(name) => {
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                let pos = adapters
                    .iter()
                    .position(|a| {
                        a.get_info()
                            .name
                            .to_lowercase()
                            .contains(&name.to_lowercase())
                    })
                    .ok_or_else(|| format!("GPUCUR_ADAPTER={name:?} matches none of {names:?}"))?;
                adapters.swap_remove(pos)
            }
            None => adapters.swap_remove(0),
        };
        let info = adapter.get_info();
        // The same request burn's WGSL runtime makes for itself, so burn can share the device.
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("gpucur"),
                required_features: adapter
                    .features()
                    .difference(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS),
                required_limits: adapter.limits(),
                memory_hints: wgpu::MemoryHints::MemoryUsage,
                trace: wgpu::Trace::Off,
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
            })
            .await
            .map_err(|e| format!("request_device on {}: {e}", info.name))?;
        Ok(GpuContext {
            instance,
            adapter,
            device,
            queue,
            info,
            host_reads: AtomicU64::new(0),
            host_read_bytes: AtomicU64::new(0),
            burn: Mutex::new(None),
        })
    }

    /// True for lavapipe / llvmpipe and other CPU adapters.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// `"NAME (TYPE, BACKEND, DRIVER)"`.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}, {} {})",
            self.info.name,
            self.info.device_type,
            self.info.backend,
            self.info.driver,
            self.info.driver_info
        )
    }

    /// Largest storage-buffer binding this device allows, in bytes.
    pub fn max_binding(&self) -> u64 {
        (self.device.limits().max_storage_buffer_binding_size as u64)
            .min(self.device.limits().max_buffer_size)
    }

    /// burn's device on this same wgpu device and queue (registered once per process).
    pub fn burn_device(&self) -> Result<burn::tensor::Device> {
        let mut slot = self.burn.lock().expect("burn device lock poisoned");
        if let Some(d) = slot.as_ref() {
            return Ok(d.clone());
        }
        let setup = burn::tensor::wgpu::WgpuSetup {
            instance: self.instance.clone(),
            adapter: self.adapter.clone(),
            device: self.device.clone(),
            queue: self.queue.clone(),
            backend: self.info.backend,
        };
        let dev = burn::tensor::Device::wgpu_options()
            .setup(setup)
            .init()
            .map_err(|e| Error::Gpu(format!("registering the wgpu device with burn: {e}")))?;
        *slot = Some(dev.clone());
        Ok(dev)
    }

    /// A buffer of `size` bytes (rounded up to 4) with `usage`.
    pub fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(4).div_ceil(4) * 4,
            usage,
            mapped_at_creation: false,
        })
    }

    /// A storage buffer (read-write, copy source and destination).
    pub fn storage(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.buffer(
            label,
            size,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        )
    }

    /// A storage buffer initialised with `data`.
    pub fn storage_init(&self, label: &str, data: &[u8]) -> wgpu::Buffer {
        let buf = self.storage(label, data.len() as u64);
        self.write(&buf, 0, data);
        buf
    }

    /// A uniform buffer initialised with `data`.
    pub fn uniform_init(&self, label: &str, data: &[u8]) -> wgpu::Buffer {
        let buf = self.buffer(
            label,
            data.len() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        self.write(&buf, 0, data);
        buf
    }

    /// Queue a write of `data` (padded to a multiple of 4 bytes) at `offset`.
    pub fn write(&self, buf: &wgpu::Buffer, offset: u64, data: &[u8]) {
        if data.is_empty() {
            return;
        }
        if data.len() % 4 == 0 {
            self.queue.write_buffer(buf, offset, data);
        } else {
            let mut padded = data.to_vec();
            padded.resize(data.len().div_ceil(4) * 4, 0);
            self.queue.write_buffer(buf, offset, &padded);
        }
    }

    /// Copy `len` bytes of `buf` from `offset` to the host and wait. Every call is counted
    /// ([`GpuContext::host_reads`]), so tests can assert that a loop reads nothing per step.
    pub fn read(&self, buf: &wgpu::Buffer, offset: u64, len: u64) -> Result<Vec<u8>> {
        if len == 0 {
            return Ok(Vec::new());
        }
        let padded = len.div_ceil(4) * 4;
        let staging = self.buffer(
            "readback",
            padded,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buf, offset, &staging, 0, padded);
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu(format!("device poll failed: {e}")))?;
        rx.recv()
            .map_err(|_| Error::Gpu("map callback dropped".into()))?
            .map_err(|e| Error::Gpu(format!("mapping a read-back buffer failed: {e}")))?;
        let data = staging
            .slice(..)
            .get_mapped_range()
            .map_err(|e| Error::Gpu(format!("mapped range: {e}")))?[..len as usize]
            .to_vec();
        staging.unmap();
        self.host_reads.fetch_add(1, Ordering::Relaxed);
        self.host_read_bytes.fetch_add(len, Ordering::Relaxed);
        THREAD_READS.with(|c| {
            let (n, b) = c.get();
            c.set((n + 1, b + len));
        });
        Ok(data)
    }

    /// Read `len` values of a `Pod` type from `buf`.
    pub fn read_pod<T: bytemuck::Pod>(
        &self,
        buf: &wgpu::Buffer,
        offset: u64,
        len: usize,
    ) -> Result<Vec<T>> {
        let bytes = self.read(buf, offset, (len * std::mem::size_of::<T>()) as u64)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    /// Wait until the queue is idle.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Gpu(format!("device poll failed: {e}")))
    }

    /// Number of device→host reads made through [`GpuContext::read`] so far.
    pub fn host_reads(&self) -> u64 {
        self.host_reads.load(Ordering::Relaxed)
    }

    /// (reads, bytes) made through [`GpuContext::read`] by the calling thread so far, on any
    /// context: what a loop running on this thread downloaded, whatever other threads do.
    pub fn thread_reads() -> (u64, u64) {
        THREAD_READS.with(|c| c.get())
    }

    /// Bytes read back through [`GpuContext::read`] so far.
    pub fn host_read_bytes(&self) -> u64 {
        self.host_read_bytes.load(Ordering::Relaxed)
    }
}

/// How a compute kernel binds one buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

/// One compute pipeline with its explicit bind-group layout (group 0, bindings 0..n in order).
pub struct Kernel {
    /// The pipeline.
    pub pipeline: wgpu::ComputePipeline,
    /// Its group-0 layout.
    pub layout: wgpu::BindGroupLayout,
    /// Workgroup size along x, as declared in the shader.
    pub workgroup: u32,
    label: String,
}

/// Join WGSL sources (e.g. `common/rng.wgsl` + an env's own file) into one module's text.
pub fn wgsl(parts: &[&str]) -> String {
    parts.join("\n")
}

impl Kernel {
    /// Compile `source`'s `entry` with `bindings` in binding order. `workgroup` must match the
    /// shader's `@workgroup_size` x.
    pub fn new(
        ctx: &GpuContext,
        label: &str,
        source: &str,
        entry: &str,
        bindings: &[Binding],
        workgroup: u32,
    ) -> Kernel {
        let entries: Vec<wgpu::BindGroupLayoutEntry> = bindings
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: match b {
                        Binding::Uniform => wgpu::BufferBindingType::Uniform,
                        Binding::Read => wgpu::BufferBindingType::Storage { read_only: true },
                        Binding::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(label),
                entries: &entries,
            });
        let pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        let pipeline = ctx
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: Some(&pl),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            });
        Kernel {
            pipeline,
            layout,
            workgroup,
            label: label.to_string(),
        }
    }

    /// A bind group over whole buffers, in binding order.
    pub fn bind(&self, ctx: &GpuContext, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let bindings: Vec<wgpu::BindingResource> =
            buffers.iter().map(|b| b.as_entire_binding()).collect();
        self.bind_resources(ctx, &bindings)
    }

    /// A bind group over arbitrary buffer bindings (e.g. a slice of a burn tensor's buffer).
    pub fn bind_resources(
        &self,
        ctx: &GpuContext,
        resources: &[wgpu::BindingResource],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = resources
            .iter()
            .enumerate()
            .map(|(i, r)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: r.clone(),
            })
            .collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&self.label),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// Record a dispatch covering `threads` invocations along x (2-D grid when above the
    /// 65,535-workgroup limit; shaders flatten `gid.x + gid.y * num_workgroups.x * size`).
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        group: &wgpu::BindGroup,
        threads: u32,
    ) {
        let groups = threads.div_ceil(self.workgroup).max(1);
        let (x, y) = if groups <= 65_535 {
            (groups, 1)
        } else {
            (65_535, groups.div_ceil(65_535))
        };
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }
}
