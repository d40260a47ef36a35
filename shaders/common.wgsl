// Shared by lidar.wgsl and grid.wgsl (prepended to each by src/sim/sensor/gpu.rs).
// Every struct here is mirrored by a #[repr(C)] bytemuck::Pod type in gpu.rs; the test
// tests/gpu_layout.rs checks sizes and offsets against naga's reflection of this file.

// Invocations per workgroup of both kernels (Rust: WORKGROUP_SIZE).
const WORKGROUP_SIZE: u32 = 256u;
// Stands in for +infinity: WGSL has no infinity literal.
const FAR_AWAY: f32 = 3.0e38;

const HIT_NONE: u32 = 0u;
const HIT_WALL: u32 = 1u;
const HIT_TARGET: u32 = 2u;

const NO_BEAM: u32 = 0xffffffffu;

// One env's world: its acceleration grid (a CSR slice of `cell_start` and `items`) and
// the target pole. World frame, metres.
struct EnvWorld {
    origin: vec2<f32>,
    target_pos: vec2<f32>,
    cell: f32,
    target_radius: f32,
    nx: u32,
    ny: u32,
    // Where this env's `nx * ny + 1` cell offsets start in `cell_start`.
    cell_base: u32,
    // Where this env's segments start in `items`; `cell_start` values are relative to it.
    item_base: u32,
}

// A wall side from `a` to `b`, wound counter-clockwise (solid on its left).
struct Segment {
    a: vec2<f32>,
    b: vec2<f32>,
}

// The robot's world-frame position and heading as (cos θ, sin θ), computed on the CPU so
// that both backends cast bit-identical beam directions.
struct Pose {
    position: vec2<f32>,
    heading: vec2<f32>,
}

// One grid cell's nearest beam (or NO_BEAM) and its distance from the robot, m.
struct GridCell {
    beam: u32,
    r: f32,
}

struct SenseParams {
    // Envs sensed by this dispatch: `rows[0..row_count]` are their indices.
    row_count: u32,
    beams: u32,
    range_min: f32,
    range_max: f32,
    far_cells: u32,
    near_cells: u32,
    far_half_cell: f32,
    near_half_cell: f32,
}

// The linear invocation index of a 2D dispatch: large batches need more than the 65535
// workgroups one dimension allows.
fn invocation_index(wg: vec3<u32>, groups: vec3<u32>, local: u32) -> u32 {
    return (wg.y * groups.x + wg.x) * WORKGROUP_SIZE + local;
}
