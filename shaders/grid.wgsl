// The occupancy grids: one invocation per (sensed env, cell of the far or the near grid),
// the table-driven gather of src/sim/sensor/cpu.rs (`fill_grid`, `cell_state`).

@group(0) @binding(0) var<uniform> params: SenseParams;
@group(0) @binding(1) var<storage, read> rows: array<u32>;
// The far grid's cells, then the near grid's.
@group(0) @binding(2) var<storage, read> table: array<GridCell>;
@group(0) @binding(3) var<storage, read> ranges: array<f32>;
@group(0) @binding(4) var<storage, read> hits: array<u32>;
// [N, 2, H, W]: channel 0 occupancy, channel 1 target.
@group(0) @binding(5) var<storage, read_write> far: array<f32>;
@group(0) @binding(6) var<storage, read_write> near: array<f32>;

const FREE: f32 = 0.0;
const UNKNOWN: f32 = 0.5;
const OCCUPIED: f32 = 1.0;

// (occupancy, target) of a cell at distance `r` whose beam returned `range` and `hit_class`.
fn cell_state(r: f32, half_cell: f32, range: f32, hit_class: u32) -> vec2<f32> {
    if r < range - half_cell {
        return vec2<f32>(FREE, 0.0);
    }
    if hit_class != HIT_NONE && r <= range + half_cell {
        return vec2<f32>(OCCUPIED, select(0.0, 1.0, hit_class == HIT_TARGET));
    }
    return vec2<f32>(UNKNOWN, 0.0);
}

fn state_of(env: u32, cell: GridCell, half_cell: f32) -> vec2<f32> {
    if cell.beam == NO_BEAM {
        return vec2<f32>(UNKNOWN, 0.0);
    }
    let k = env * params.beams + cell.beam;
    return cell_state(cell.r, half_cell, ranges[k], hits[k]);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn grid(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
    @builtin(local_invocation_index) local: u32,
) {
    let cells = params.far_cells + params.near_cells;
    let idx = invocation_index(wg, groups, local);
    if idx >= params.row_count * cells {
        return;
    }
    let env = rows[idx / cells];
    let c = idx % cells;
    if c < params.far_cells {
        let s = state_of(env, table[c], params.far_half_cell);
        let base = env * 2u * params.far_cells + c;
        far[base] = s.x;
        far[base + params.far_cells] = s.y;
    } else {
        let n = c - params.far_cells;
        let s = state_of(env, table[c], params.near_half_cell);
        let base = env * 2u * params.near_cells + n;
        near[base] = s.x;
        near[base + params.near_cells] = s.y;
    }
}
