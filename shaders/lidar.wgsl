// The lidar: one invocation per (sensed env, beam). Exact ray–segment intersections over
// the env's uniform grid (DDA, Amanatides & Woo), the same traversal as
// src/world/accel.rs, and the ray–pole intersection of src/world/geometry.rs.

@group(0) @binding(0) var<uniform> params: SenseParams;
@group(0) @binding(1) var<storage, read> rows: array<u32>;
@group(0) @binding(2) var<storage, read> worlds: array<EnvWorld>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> items: array<Segment>;
@group(0) @binding(5) var<storage, read> poses: array<Pose>;
// Robot-frame unit direction of every beam.
@group(0) @binding(6) var<storage, read> beam_dirs: array<vec2<f32>>;
@group(0) @binding(7) var<storage, read_write> ranges: array<f32>;
@group(0) @binding(8) var<storage, read_write> hits: array<u32>;

fn perp_dot(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return a.x * b.y - a.y * b.x;
}

// Distance along `dir` to the front of `s`, or FAR_AWAY (back faces and parallel rays miss).
fn ray_segment(origin: vec2<f32>, dir: vec2<f32>, s: Segment) -> f32 {
    let e = s.b - s.a;
    let denom = perp_dot(dir, e);
    if denom >= 0.0 {
        return FAR_AWAY;
    }
    let ao = s.a - origin;
    let tn = perp_dot(ao, e);
    let un = perp_dot(ao, dir);
    if tn <= 0.0 && un <= 0.0 && un >= denom {
        return tn / denom;
    }
    return FAR_AWAY;
}

// Distance along `dir` to the pole's boundary (0 from inside), or FAR_AWAY. The CPU
// computes this in f64; in f32 only rays within micrometres of the tangent differ.
fn ray_circle(origin: vec2<f32>, dir: vec2<f32>, center: vec2<f32>, radius: f32) -> f32 {
    let oc = origin - center;
    if dot(oc, oc) <= radius * radius {
        return 0.0;
    }
    let b = dot(oc, dir);
    if b > 0.0 {
        return FAR_AWAY;
    }
    let d = abs(perp_dot(oc, dir));
    let disc = (radius - d) * (radius + d);
    if disc < 0.0 {
        return FAR_AWAY;
    }
    return -b - sqrt(disc);
}

// Closest wall hit closer than `t_max`, else `t_max`.
fn raycast(w: EnvWorld, origin: vec2<f32>, dir: vec2<f32>, t_max: f32) -> f32 {
    let rel = origin - w.origin;
    let local = rel / w.cell;
    if local.x < 0.0 || local.y < 0.0 {
        return t_max;
    }
    var ix = i32(local.x);
    var iy = i32(local.y);
    let nx = i32(w.nx);
    let ny = i32(w.ny);
    if ix >= nx || iy >= ny {
        return t_max;
    }
    let step_x = select(-1, 1, dir.x > 0.0);
    let step_y = select(-1, 1, dir.y > 0.0);
    // An axis the ray does not move along is never crossed: its boundary stays FAR_AWAY.
    var t_next_x = FAR_AWAY;
    var dt_x = 0.0;
    if dir.x != 0.0 {
        t_next_x = (f32(ix + select(0, 1, step_x > 0)) * w.cell - rel.x) / dir.x;
        dt_x = w.cell / abs(dir.x);
    }
    var t_next_y = FAR_AWAY;
    var dt_y = 0.0;
    if dir.y != 0.0 {
        t_next_y = (f32(iy + select(0, 1, step_y > 0)) * w.cell - rel.y) / dir.y;
        dt_y = w.cell / abs(dir.y);
    }
    var best_t = t_max;
    loop {
        let c = w.cell_base + u32(iy * nx + ix);
        let first = w.item_base + cell_start[c];
        let last = w.item_base + cell_start[c + 1u];
        for (var i = first; i < last; i++) {
            best_t = min(best_t, ray_segment(origin, dir, items[i]));
        }
        if best_t <= min(t_next_x, t_next_y) {
            break;
        }
        if t_next_x < t_next_y {
            ix += step_x;
            t_next_x += dt_x;
            if ix < 0 || ix >= nx {
                break;
            }
        } else {
            iy += step_y;
            t_next_y += dt_y;
            if iy < 0 || iy >= ny {
                break;
            }
        }
    }
    return best_t;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn lidar(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
    @builtin(local_invocation_index) local: u32,
) {
    let idx = invocation_index(wg, groups, local);
    if idx >= params.row_count * params.beams {
        return;
    }
    let env = rows[idx / params.beams];
    let k = idx % params.beams;
    let w = worlds[env];
    let pose = poses[env];
    let b = beam_dirs[k];
    // glam's Vec2::rotate(heading, beam), term for term.
    let h = pose.heading;
    let dir = vec2<f32>(h.x * b.x - h.y * b.y, h.y * b.x + h.x * b.y);
    let t_pole = ray_circle(pose.position, dir, w.target_pos, w.target_radius);
    let t_max = min(params.range_max, t_pole);
    let t_wall = raycast(w, pose.position, dir, t_max);
    var t = params.range_max;
    var hit_class = HIT_NONE;
    if t_wall < t_max {
        t = t_wall;
        hit_class = HIT_WALL;
    } else if t_pole <= params.range_max {
        t = t_pole;
        hit_class = HIT_TARGET;
    }
    let out = env * params.beams + k;
    ranges[out] = max(t, params.range_min);
    hits[out] = hit_class;
}
