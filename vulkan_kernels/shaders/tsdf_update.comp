// Per-voxel projective TSDF update of the blocks of a frame, twin of
// core::tsdf::update_block (the same f32 operations in the same order, no
// contraction: `precise`). One workgroup of 64 invocations per listed
// block (list: slot, block index xyz; entries `first …` of one voxel page
// whose first slot is `page_base`), each invocation one row of 8 voxels
// along x (y = lane % 8, z = lane / 8). Each voxel is projected into the
// equirectangular depth map (the hybrid strategy's fast atan2), and each
// of the four pixels around its direction whose cone holds its centre adds
// its ray's update (distance, tangent plane, drop-off weight, fan-out,
// observations, guard, carving rule); the sum is one running-average
// update with the frame's stamp.
//
// Voxels (the page): 3 words each (distance, weight, observations | stamp
// << 16), 512 per block slot, slot-major from `page_base`; surface: one word per slot (set when a voxel
// gets a negative distance); counter[0]: voxels updated.
#version 450
layout(local_size_x = 64) in;

// Pixels (two vec4 texels each: range, carve limit, band, q; n.xyz, rho)
// and rays (scalar texels) through texel views: on llvmpipe a texel fetch
// costs ~2–3 ns a lane, a storage-buffer load ~4 ns a component.
layout(binding = 0) uniform samplerBuffer px;
layout(binding = 1) uniform samplerBuffer rays;
layout(std430, binding = 2) readonly buffer List { ivec4 list[]; };
layout(std430, binding = 3) buffer Voxels { uint vox[]; };
layout(std430, binding = 4) buffer Surface { uint surface[]; };
layout(std430, binding = 5) buffer Counter { uint counter[]; };

layout(push_constant) uniform Push {
    float r00, r01, r02, r10, r11, r12, r20, r21, r22;
    float ox, oy, oz;
    uint width;
    uint height;
    float kx;
    float ky;
    float y0;
    float cone2;
    float fan;
    float min_t2;
    float min_along;
    float max_along;
    float v;
    float delta;
    float max_weight;
    uint stamp;
    uint blocks;
    uint first;
    uint page_base;
} pc;

// The f32 values of core's constants (f32::consts::PI, FRAC_PI_2 and the
// Abramowitz & Stegun 4.4.49 coefficients), bit for bit.
#define PI uintBitsToFloat(0x40490fdbu)
#define HALF_PI uintBitsToFloat(0x3fc90fdbu)
#define A0 uintBitsToFloat(0x3f7ff738u)
#define A1 uintBitsToFloat(0xbea91d04u)
#define A2 uintBitsToFloat(0x3e3876e2u)
#define A3 uintBitsToFloat(0xbdae5a36u)
#define A4 uintBitsToFloat(0x3caaae5fu)

float fast_atan2(float y, float x) {
    float ax = abs(x);
    float ay = abs(y);
    float mx = ax > ay ? ax : ay;
    float mn = ax > ay ? ay : ax;
    precise float a = mx > 0.0 ? mn / mx : 0.0;
    precise float s = a * a;
    precise float r = a * (A0 + s * (A1 + s * (A2 + s * (A3 + s * A4))));
    precise float r1 = ay > ax ? HALF_PI - r : r;
    precise float r2 = x < 0.0 ? PI - r1 : r1;
    return y < 0.0 ? -r2 : r2;
}

float dropoff_weight(float d, float rho) {
    if (d > -pc.v && d > -pc.delta) {
        return rho;
    } else if (d > -pc.delta) {
        precise float w = rho * (pc.delta + d) / (pc.delta - pc.v);
        return w;
    }
    return 0.0;
}

uint round_count(float x) {
    if (x >= 65535.0) {
        return 65535u;
    }
    uint r = uint(x);
    precise float frac = x - float(r);
    return r + (frac >= 0.5 ? 1u : 0u);
}

uint wrap_column(uint i, uint w) {
    if (i < w) {
        return i;
    } else if (i - w < w) {
        return i - w;
    }
    return i % w;
}

void main() {
    uint gid = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint entry = gid / 64u;
    if (entry >= pc.blocks) {
        return;
    }
    uint lane = gid % 64u;
    uint j = lane % 8u;
    uint k = lane / 8u;
    ivec4 e = list[pc.first + entry];
    uint slot = uint(e.x);
    uint local = slot - pc.page_base;
    uint w = pc.width;
    uint h = pc.height;
    uint updated = 0u;
    bool negative = false;
    for (uint i = 0u; i < 8u; ++i) {
        ivec3 g = ivec3(e.y * 8 + int(i), e.z * 8 + int(j), e.w * 8 + int(k));
        precise float cw0 = (float(g.x) + 0.5) * pc.v - pc.ox;
        precise float cw1 = (float(g.y) + 0.5) * pc.v - pc.oy;
        precise float cw2 = (float(g.z) + 0.5) * pc.v - pc.oz;
        // R_world_rigᵀ · cw.
        precise float c0 = pc.r00 * cw0 + pc.r10 * cw1 + pc.r20 * cw2;
        precise float c1 = pc.r01 * cw0 + pc.r11 * cw1 + pc.r21 * cw2;
        precise float c2 = pc.r02 * cw0 + pc.r12 * cw1 + pc.r22 * cw2;
        precise float t2 = c0 * c0 + c1 * c1 + c2 * c2;
        precise float hz2 = c0 * c0 + c2 * c2;
        precise float hz = sqrt(hz2);
        float lam = fast_atan2(c0, c2);
        float phi = fast_atan2(c1, hz);
        precise float col = (lam + PI) * pc.kx;
        precise float rowf = phi * pc.ky + pc.y0;
        uint cf = uint(col);
        float rf = floor(rowf);
        uint cols[2] = uint[2](wrap_column(cf, w), wrap_column(cf + 1u, w));
        precise float sw = 0.0;
        precise float swd = 0.0;
        uint so = 0u;
        for (uint dr = 0u; dr < 2u; ++dr) {
            precise float rr = rf + float(dr);
            if (!(rr >= 0.0 && rr < float(h))) {
                continue;
            }
            uint ri = uint(rr);
            uint rrow = 2u * (w + ri);
            vec2 rs = vec2(texelFetch(rays, int(rrow)).x, texelFetch(rays, int(rrow + 1u)).x);
            for (uint q = 0u; q < 2u; ++q) {
                uint ci = cols[q];
                vec2 cs = vec2(texelFetch(rays, int(2u * ci)).x,
                               texelFetch(rays, int(2u * ci + 1u)).x);
                precise float ray0 = rs.y * cs.x;
                float ray1 = rs.x;
                precise float ray2 = rs.y * cs.y;
                precise float t = ray0 * c0 + ray1 * c1 + ray2 * c2;
                precise float tt = t * t;
                precise float lateral = t2 - tt;
                precise float cone = pc.cone2 * tt;
                if (!(t > 0.0) || lateral > cone) {
                    continue;
                }
                int base = int(2u * (ri * w + ci));
                vec4 pa = texelFetch(px, base);
                float range = pa.x;
                float carve_limit = pa.y;
                float band = pa.z;
                precise float along = range - t;
                if (!(along >= pc.min_along && along <= pc.max_along)) {
                    continue;
                }
                vec4 pb = texelFetch(px, base + 1);
                float d = along;
                if (along < band) {
                    precise float plane = pb.x * c0 + pb.y * c1 + pb.z * c2 - pa.w;
                    d = plane;
                }
                if (d >= pc.delta && t > carve_limit) {
                    continue;
                }
                precise float f = pc.fan / (tt > pc.min_t2 ? tt : pc.min_t2);
                f = f > 1.0 ? f : 1.0;
                precise float rho_f = pb.w * f;
                float wt = dropoff_weight(d, rho_f);
                if (wt > 0.0) {
                    sw = sw + wt;
                    swd = swd + wt * (d < pc.delta ? d : pc.delta);
                    so += round_count(f);
                }
            }
        }
        if (sw > 0.0) {
            precise float d = swd / sw;
            negative = negative || d < 0.0;
            uint obs = so < 65535u ? so : 65535u;
            uint at = 3u * ((local * 8u + k) * 64u + j * 8u + i);
            float dist = uintBitsToFloat(vox[at]);
            float weight = uintBitsToFloat(vox[at + 1u]);
            uint packed = vox[at + 2u];
            precise float total = weight + sw;
            precise float nd = (dist * weight + d * sw) / total;
            float nw = total < pc.max_weight ? total : pc.max_weight;
            uint o2 = min((packed & 0xffffu) + obs, 65535u);
            vox[at] = floatBitsToUint(nd);
            vox[at + 1u] = floatBitsToUint(nw);
            vox[at + 2u] = o2 | (pc.stamp << 16);
            updated += 1u;
        }
    }
    if (negative) {
        atomicOr(surface[slot], 1u);
    }
    if (updated > 0u) {
        atomicAdd(counter[0], updated);
    }
}
