// The blocks of a TSDF frame, twin of core::tsdf::for_each_frame_block
// (the same f32 operations in the same order, no contraction: `precise`).
// One invocation per pixel: the samples O + t·dir of the pixel's segments
// (ProjectiveFrame::segments) at t = t0 + k·step, the last clamped to t1;
// each sample's block b = floor((O + t·dir)·inv_block) sets flags[b − box_min]
// (x fastest) once per run of equal blocks along the ray. A block outside the
// box counts in the word after the box (the host treats it as an error).
//
// Pixels: 8 floats each (range, carve limit, band, q, n.xyz, rho;
// ProjectivePixel::words); rays: W (sin λ, cos λ) then H (sin φ, cos φ).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Pixels { float px[]; };
layout(std430, binding = 1) readonly buffer Rays { vec2 rays[]; };
layout(std430, binding = 2) buffer Flags { uint flags[]; };

layout(push_constant) uniform Push {
    float r00, r01, r02, r10, r11, r12, r20, r21, r22;
    float ox, oy, oz;
    int bx0, by0, bz0;
    uint nx, ny, nz;
    float inv_block;
    float step;
    float inv_step;
    float delta;
    float v;
    uint carve;
    uint width;
    uint height;
} pc;

const uint MAX_SAMPLES = 65536u;

void walk(vec3 o, vec3 dir, float t0, float t1, inout ivec3 last, inout bool have) {
    precise float span = (t1 - t0) * pc.inv_step;
    float kf = ceil(span);
    uint k_max = kf < float(MAX_SAMPLES) ? uint(kf) : MAX_SAMPLES;
    uint box = pc.nx * pc.ny * pc.nz;
    for (uint k = 0u; k <= k_max; ++k) {
        precise float t = t0 + float(k) * pc.step;
        t = t < t1 ? t : t1;
        precise float px_ = (o.x + dir.x * t) * pc.inv_block;
        precise float py_ = (o.y + dir.y * t) * pc.inv_block;
        precise float pz_ = (o.z + dir.z * t) * pc.inv_block;
        ivec3 b = ivec3(int(floor(px_)), int(floor(py_)), int(floor(pz_)));
        if (have && b == last) {
            continue;
        }
        have = true;
        last = b;
        ivec3 rel = b - ivec3(pc.bx0, pc.by0, pc.bz0);
        if (rel.x < 0 || rel.y < 0 || rel.z < 0 || uint(rel.x) >= pc.nx || uint(rel.y) >= pc.ny
            || uint(rel.z) >= pc.nz) {
            atomicAdd(flags[box], 1u);
            continue;
        }
        atomicOr(flags[(uint(rel.z) * pc.ny + uint(rel.y)) * pc.nx + uint(rel.x)], 1u);
    }
}

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.width * pc.height) {
        return;
    }
    float inf = uintBitsToFloat(0x7f800000u);
    uint base = 8u * p;
    float range = px[base];
    float carve_limit = px[base + 1u];
    float band = px[base + 2u];
    // ProjectiveFrame::segments.
    float s0a = 0.0, s0b = 0.0, s1a = 0.0, s1b = 0.0;
    uint count = 0u;
    if (range == -inf) {
        return;
    }
    if (range == inf) {
        if (pc.carve != 0u && carve_limit > 0.0) {
            s0b = carve_limit;
            count = 1u;
        }
    } else {
        precise float t1 = range + (pc.delta + pc.v);
        float from_ = band > pc.delta ? band : pc.delta;
        precise float b0 = range - (from_ + pc.v);
        b0 = b0 > 0.0 ? b0 : 0.0;
        if (pc.carve != 0u && carve_limit > 0.0) {
            float c1 = carve_limit < t1 ? carve_limit : t1;
            if (c1 >= b0) {
                s0b = t1;
                count = 1u;
            } else {
                s0b = c1;
                s1a = b0;
                s1b = t1;
                count = 2u;
            }
        } else {
            s0a = b0;
            s0b = t1;
            count = 1u;
        }
    }
    if (count == 0u) {
        return;
    }
    uint x = p % pc.width;
    uint y = p / pc.width;
    vec2 cs = rays[x];
    vec2 rs = rays[pc.width + y];
    precise float rx = rs.y * cs.x;
    float ry = rs.x;
    precise float rz = rs.y * cs.y;
    precise float dx = pc.r00 * rx + pc.r01 * ry + pc.r02 * rz;
    precise float dy = pc.r10 * rx + pc.r11 * ry + pc.r12 * rz;
    precise float dz = pc.r20 * rx + pc.r21 * ry + pc.r22 * rz;
    vec3 o = vec3(pc.ox, pc.oy, pc.oz);
    vec3 dir = vec3(dx, dy, dz);
    ivec3 last = ivec3(0);
    bool have = false;
    walk(o, dir, s0a, s0b, last, have);
    if (count == 2u) {
        walk(o, dir, s1a, s1b, last, have);
    }
}
