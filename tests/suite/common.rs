//! Helpers shared by the test modules.

#![allow(dead_code)]

use std::path::Path;
use std::sync::Arc;

use gpucur::gpu::GpuContext;

/// The shared wgpu context. Panics (fails the test) when no adapter exists: CI installs
/// lavapipe, so a missing adapter is a broken machine, not a reason to skip.
pub fn gpu() -> Arc<GpuContext> {
    GpuContext::shared().unwrap_or_else(|e| {
        panic!("no wgpu adapter ({e}); install mesa-vulkan-drivers + libvulkan1 (lavapipe)")
    })
}

/// The byte size and the (name, offset) of each member of WGSL struct `name` in `source`, as
/// naga (the WGSL compiler inside wgpu) lays it out for storage buffers.
pub fn wgsl_struct(source: &str, name: &str) -> (u32, Vec<(String, u32)>) {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("WGSL does not parse: {}", e.emit_to_string(source)));
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the WGSL source"));
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (
            *span,
            members
                .iter()
                .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                .collect(),
        ),
        other => panic!("{name} is not a struct: {other:?}"),
    }
}

/// Assert that a `#[repr(C)]` Rust struct and a WGSL struct agree: same size, same member
/// names in the same order, same offsets.
#[macro_export]
macro_rules! assert_layout {
    ($rust:ty, $source:expr, $wgsl:expr, [$($field:ident),* $(,)?]) => {{
        let (span, members) = $crate::common::wgsl_struct($source, $wgsl);
        let rust: Vec<(String, u32)> =
            vec![$((stringify!($field).to_string(), std::mem::offset_of!($rust, $field) as u32)),*];
        assert_eq!(members, rust, "member names/offsets of {} vs WGSL {}", stringify!($rust), $wgsl);
        assert_eq!(span as usize, std::mem::size_of::<$rust>(), "size of {} vs WGSL {}", stringify!($rust), $wgsl);
    }};
}

/// Every line of a JSON-lines file, each of which must parse.
pub fn jsonl(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
