//! burn tensors and env shaders share one wgpu device: a WGSL pass writes straight into a
//! burn tensor's storage and burn sees it, step after step; burn's own results are read by
//! a WGSL pass without a host round trip.

use burn::tensor::{Int, Tensor, TensorData};
use gpucur::gpu::{Binding, Kernel};
use gpucur::interop;

const WRITE: &str = r#"
@group(0) @binding(0) var<uniform> step: vec4<u32>;
@group(0) @binding(1) var<storage, read_write> out: array<i32>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= arrayLength(&out) { return; }
    out[gid.x] = i32(gid.x) * 3 + i32(step.x) * 1000;
}
"#;

const READ: &str = r#"
@group(0) @binding(0) var<storage, read> src: array<i32>;
@group(0) @binding(1) var<storage, read_write> dst: array<i32>;
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= arrayLength(&dst) { return; }
    dst[gid.x] = src[gid.x] + 1;
}
"#;

#[test]
fn shader_writes_into_burn_tensor_and_reads_burn_results() {
    let ctx = crate::common::gpu();
    let dev = ctx.burn_device().unwrap();
    let n = 64 * 16;
    let tensor = Tensor::<2, Int>::zeros([64, 16], &dev);
    let write = Kernel::new(
        &ctx,
        "write",
        WRITE,
        "main",
        &[Binding::Uniform, Binding::ReadWrite],
        64,
    );
    for step in 0..3u32 {
        let buf = interop::int_buffer(&tensor).unwrap();
        let uni = ctx.uniform_init("step", bytemuck::cast_slice(&[step, 0, 0, 0]));
        let bg = write.bind_resources(
            &ctx,
            &[
                uni.as_entire_binding(),
                wgpu::BindingResource::Buffer(buf.binding()),
            ],
        );
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            write.dispatch(&mut pass, &bg, n as u32);
        }
        interop::submit(&ctx, enc);
        // burn now computes on what the shader wrote.
        let seen: Vec<i32> = (tensor.clone() * 2).into_data().try_into_vec().unwrap();
        let want: Vec<i32> = (0..n as i32)
            .map(|i| (i * 3 + step as i32 * 1000) * 2)
            .collect();
        assert_eq!(seen, want, "step {step}");
    }

    // The other way: a burn result consumed by a shader.
    let made = Tensor::<1, Int>::from_data(
        TensorData::new((0..n as i32).collect::<Vec<_>>(), [n]),
        &dev,
    ) * 5;
    let src = interop::int_buffer(&made).unwrap();
    let dst = ctx.storage("dst", n as u64 * 4);
    let read = Kernel::new(
        &ctx,
        "read",
        READ,
        "main",
        &[Binding::Read, Binding::ReadWrite],
        64,
    );
    let bg = read.bind_resources(
        &ctx,
        &[
            wgpu::BindingResource::Buffer(src.binding()),
            dst.as_entire_binding(),
        ],
    );
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        read.dispatch(&mut pass, &bg, n as u32);
    }
    interop::submit(&ctx, enc);
    let got: Vec<i32> = ctx.read_pod(&dst, 0, n).unwrap();
    assert_eq!(got, (0..n as i32).map(|i| i * 5 + 1).collect::<Vec<_>>());
}
