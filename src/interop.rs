//! GPU-to-GPU hand-off between the envs' wgpu buffers and burn tensors on the same device.
//!
//! burn's wgpu backend runs on the process's one wgpu device ([`GpuContext::burn_device`]), so
//! a burn tensor's storage is an ordinary `wgpu::Buffer` slice. [`TensorBuffer`] digs it out
//! (tensor primitive → CubeCL handle → the server's managed resource) and keeps the
//! allocation pinned while it lives, so an env shader can bind it directly or a copy can fill
//! it. Getting the resource also flushes burn's pending work on that tensor to the queue, so
//! anything submitted afterwards sees burn's writes, and burn's later work sees ours.

use burn::cubecl::wgpu::{AutoCompiler, WgpuResource, WgpuServer};
use burn::tensor::{Int, Tensor};

use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// A burn tensor's wgpu storage, pinned in place while this value lives.
pub struct TensorBuffer {
    buffer: wgpu::Buffer,
    offset: u64,
    /// Bytes the tensor occupies (the resource may be padded).
    pub len: u64,
    // The server's managed resource: while it lives the allocation is neither freed, reused
    // nor moved.
    _pin: Box<dyn std::any::Any>,
}

impl TensorBuffer {
    /// The buffer the tensor lives in.
    pub fn buffer(&self) -> &wgpu::Buffer {
        &self.buffer
    }
    /// Byte offset of the tensor inside [`TensorBuffer::buffer`].
    pub fn offset(&self) -> u64 {
        self.offset
    }
    /// A binding over exactly the tensor's bytes (rounded up to 4).
    pub fn binding(&self) -> wgpu::BufferBinding<'_> {
        wgpu::BufferBinding {
            buffer: self.buffer(),
            offset: self.offset(),
            size: std::num::NonZeroU64::new(self.len.next_multiple_of(4)),
        }
    }
}

fn pin(prim: burn::backend::wgpu::CubeTensor) -> Result<TensorBuffer> {
    let elems: usize = prim.meta.shape().iter().product();
    let len = (elems * prim.dtype.size()) as u64;
    if !prim.is_contiguous() {
        return Err(Error::Gpu(
            "tensor hand-off needs a contiguous tensor".into(),
        ));
    }
    let managed = prim
        .client
        .get_resource::<WgpuServer<AutoCompiler>>(prim.handle.clone())
        .map_err(|e| Error::Gpu(format!("burn tensor storage: {e:?}")))?;
    let WgpuResource { buffer, offset, .. } = managed.resource().clone();
    Ok(TensorBuffer {
        buffer,
        offset,
        len,
        _pin: Box::new(managed),
    })
}

/// The storage of an int tensor that lives on burn's wgpu device.
pub fn int_buffer<const D: usize>(t: &Tensor<D, Int>) -> Result<TensorBuffer> {
    let prim = t
        .clone()
        .try_into_primitive::<burn::backend::Wgpu>()
        .map_err(|e| Error::Gpu(format!("not a wgpu tensor: {e:?}")))?;
    pin(prim)
}

/// The storage of a float tensor that lives on burn's wgpu device.
pub fn float_buffer<const D: usize>(t: &Tensor<D>) -> Result<TensorBuffer> {
    let prim = t
        .clone()
        .try_into_primitive::<burn::backend::Wgpu>()
        .map_err(|e| Error::Gpu(format!("not a wgpu tensor: {e:?}")))?;
    pin(prim)
}

/// Record a copy of `len` bytes from `src` (at `src_offset`) into a tensor's storage.
pub fn copy_into(
    encoder: &mut wgpu::CommandEncoder,
    src: &wgpu::Buffer,
    src_offset: u64,
    dst: &TensorBuffer,
    len: u64,
) -> Result<()> {
    if len > dst.len.next_multiple_of(4) {
        return Err(Error::Usage(format!(
            "copy of {len} bytes into a tensor of {} bytes",
            dst.len
        )));
    }
    encoder.copy_buffer_to_buffer(
        src,
        src_offset,
        dst.buffer(),
        dst.offset(),
        len.next_multiple_of(4),
    );
    Ok(())
}

/// Submit `encoder` on the shared queue.
pub fn submit(ctx: &GpuContext, encoder: wgpu::CommandEncoder) {
    ctx.queue.submit([encoder.finish()]);
}
