//! The counter-based RNG gives the same numbers in WGSL (on the shared wgpu device) and Rust.

use gpucur::env::rng;
use gpucur::gpu::{self, Binding, Kernel};

const RNG: &str = include_str!("../../shaders/common/rng.wgsl");

const PROBE: &str = r#"
@group(0) @binding(0) var<storage, read> inputs: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read_write> outputs: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&outputs) { return; }
    let v = inputs[i];
    let key = rng_key(v.x, v.y, v.z, v.w);
    outputs[i] = rng_u32(key, i % 7u) ^ (rng_below(key, i, 17u) << 27u);
}
"#;

#[test]
fn wgsl_rng_matches_rust_twin() {
    let ctx = crate::common::gpu();
    let n = 4096u32;
    let inputs: Vec<[u32; 4]> = (0..n)
        .map(|i| [i.wrapping_mul(2654435761), i % 97, i / 13, i.wrapping_mul(40503) ^ 0xdead_beef])
        .collect();
    let expect: Vec<u32> = inputs
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let key = rng::rng_key(v[0], v[1], v[2], v[3]);
            rng::rng_u32(key, i as u32 % 7) ^ (rng::rng_below(key, i as u32, 17) << 27)
        })
        .collect();
    let src = gpu::wgsl(&[RNG, PROBE]);
    let k = Kernel::new(&ctx, "rng probe", &src, "main", &[Binding::Read, Binding::ReadWrite], 64);
    let inb = ctx.storage_init("in", bytemuck::cast_slice(&inputs));
    let outb = ctx.storage("out", n as u64 * 4);
    let bg = k.bind(&ctx, &[&inb, &outb]);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        k.dispatch(&mut pass, &bg, n);
    }
    ctx.queue.submit([enc.finish()]);
    let got: Vec<u32> = ctx.read_pod(&outb, 0, n as usize).unwrap();
    assert_eq!(got, expect);
}
