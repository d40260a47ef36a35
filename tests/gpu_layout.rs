//! GPU layout: both kernels parse and validate with naga, and every struct they read has
//! the size, field order and offsets of its `#[repr(C)]` Rust mirror. Needs no adapter.

use std::mem::{offset_of, size_of};

use hrlnav::sim::sensor::gpu::{GRID_WGSL, GpuEnvWorld, GpuGridCell, GpuPose, LIDAR_WGSL, SenseParams, WORKGROUP_SIZE, dispatch_size};
use hrlnav::world::geometry::Segment;
use naga::valid::{Capabilities, ValidationFlags, Validator};

fn module(source: &str, name: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    Validator::new(ValidationFlags::all(), Capabilities::empty()).validate(&module).unwrap_or_else(|e| panic!("{name} fails validation: {e:?}"));
    module
}

/// `(size, [(field, offset)])` of the WGSL struct `name`.
fn wgsl_struct(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let ty = module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("no struct {name}")).1;
    match &ty.inner {
        naga::TypeInner::Struct { members, span } => (*span, members.iter().map(|m| (m.name.clone().unwrap(), m.offset)).collect()),
        other => panic!("{name} is not a struct: {other:?}"),
    }
}

fn assert_layout(module: &naga::Module, name: &str, size: usize, fields: &[(&str, usize)]) {
    let (wgsl_size, wgsl_fields) = wgsl_struct(module, name);
    let rust: Vec<(String, u32)> = fields.iter().map(|&(f, o)| (f.to_string(), o as u32)).collect();
    assert_eq!(wgsl_fields, rust, "{name}: fields and offsets");
    assert_eq!(wgsl_size as usize, size, "{name}: size");
}

#[test]
fn gpu_kernels_validate_and_mirror_the_rust_structs() {
    for (name, source, entry) in [("lidar", LIDAR_WGSL, "lidar"), ("grid", GRID_WGSL, "grid")] {
        let m = module(source, name);
        let ep = m.entry_points.iter().find(|e| e.name == entry).unwrap_or_else(|| panic!("{name}: no entry point {entry}"));
        assert_eq!(ep.workgroup_size, [WORKGROUP_SIZE, 1, 1], "{name}: workgroup size");
        assert_layout(
            &m,
            "SenseParams",
            size_of::<SenseParams>(),
            &[
                ("row_count", offset_of!(SenseParams, row_count)),
                ("beams", offset_of!(SenseParams, beams)),
                ("range_min", offset_of!(SenseParams, range_min)),
                ("range_max", offset_of!(SenseParams, range_max)),
                ("far_cells", offset_of!(SenseParams, far_cells)),
                ("near_cells", offset_of!(SenseParams, near_cells)),
                ("far_half_cell", offset_of!(SenseParams, far_half_cell)),
                ("near_half_cell", offset_of!(SenseParams, near_half_cell)),
            ],
        );
        assert_layout(&m, "GridCell", size_of::<GpuGridCell>(), &[("beam", offset_of!(GpuGridCell, beam)), ("r", offset_of!(GpuGridCell, r))]);
    }
    let m = module(LIDAR_WGSL, "lidar");
    assert_layout(
        &m,
        "EnvWorld",
        size_of::<GpuEnvWorld>(),
        &[
            ("origin", offset_of!(GpuEnvWorld, origin)),
            ("target_pos", offset_of!(GpuEnvWorld, target_pos)),
            ("cell", offset_of!(GpuEnvWorld, cell)),
            ("target_radius", offset_of!(GpuEnvWorld, target_radius)),
            ("nx", offset_of!(GpuEnvWorld, nx)),
            ("ny", offset_of!(GpuEnvWorld, ny)),
            ("cell_base", offset_of!(GpuEnvWorld, cell_base)),
            ("item_base", offset_of!(GpuEnvWorld, item_base)),
        ],
    );
    assert_layout(&m, "Segment", size_of::<Segment>(), &[("a", offset_of!(Segment, a)), ("b", offset_of!(Segment, b))]);
    assert_layout(&m, "Pose", size_of::<GpuPose>(), &[("position", offset_of!(GpuPose, position)), ("heading", offset_of!(GpuPose, heading))]);
}

#[test]
fn gpu_dispatch_covers_batches_beyond_one_dimension() {
    for invocations in [1, 63, 64, 65, 64 * 65535, 64 * 65535 + 1, 65536 * 5120] {
        let (x, y) = dispatch_size(invocations);
        assert!(x <= 65535 && y <= 65535, "{invocations}: {x} x {y}");
        let (groups, needed) = (x as u64 * y as u64, (invocations as u64).div_ceil(WORKGROUP_SIZE as u64));
        assert!(groups >= needed, "{invocations} not covered by {x} x {y}");
        assert!(groups - needed < y as u64, "{invocations}: {x} x {y} leaves too many groups idle");
    }
}
