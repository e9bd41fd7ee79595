// Warp and pointwise matching cost in one kernel (twin of
// core::sweep::warp::warp for every camera followed by
// core::sweep::cost::pointwise_cost; the warped values never leave
// registers). One invocation computes 4 hypotheses of one ray: it reads each
// camera's 4 lookup pixels (the tables are ray-major, `[ray][hypothesis]`,
// in chunks of rays), samples each camera's normalised image bilinearly
// from its packed taps (pack_taps.comp: one vec4 per sample) and writes the
// mean truncated |Ia − Ib| over the pairs of cameras that see the entry
// (invalid_cost below two cameras; +inf for the padding hypotheses from
// `count` on) into the ray-major cost volume.
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;   // vec4 hypothesis chunks per ray
layout(constant_id = 1) const uint CAMS = 4;  // cameras (bindings of absent ones are unused)

layout(std430, binding = 0) writeonly buffer Cost { vec4 cost[]; };
layout(std430, binding = 1) readonly buffer Lut0 { vec4 lut0[]; };
layout(std430, binding = 2) readonly buffer Lut1 { vec4 lut1[]; };
layout(std430, binding = 3) readonly buffer Lut2 { vec4 lut2[]; };
layout(std430, binding = 4) readonly buffer Lut3 { vec4 lut3[]; };
layout(std430, binding = 5) readonly buffer Lut4 { vec4 lut4[]; };
layout(std430, binding = 6) readonly buffer Lut5 { vec4 lut5[]; };
layout(std430, binding = 7) readonly buffer Lut6 { vec4 lut6[]; };
layout(std430, binding = 8) readonly buffer Lut7 { vec4 lut7[]; };
layout(std430, binding = 9) readonly buffer Taps0 { vec4 taps0[]; };
layout(std430, binding = 10) readonly buffer Taps1 { vec4 taps1[]; };
layout(std430, binding = 11) readonly buffer Taps2 { vec4 taps2[]; };
layout(std430, binding = 12) readonly buffer Taps3 { vec4 taps3[]; };
layout(std430, binding = 13) readonly buffer Taps4 { vec4 taps4[]; };
layout(std430, binding = 14) readonly buffer Taps5 { vec4 taps5[]; };
layout(std430, binding = 15) readonly buffer Taps6 { vec4 taps6[]; };
layout(std430, binding = 16) readonly buffer Taps7 { vec4 taps7[]; };

layout(push_constant) uniform Push {
    uvec2 size[8];      // camera image (width, height)
    uint entries;       // vec4 entries of this chunk of rays
    uint out_offset;    // vec4 entry of the chunk's first ray in the volume
    uint count;         // real hypotheses
    float truncation;
    float invalid_cost;
} pc;

float nan_value() { return uintBitsToFloat(0x7fc00000u); }

bool inside(vec2 uv, uint w, uint h) {
    return uv.x >= -0.5 && uv.y >= -0.5 && uv.x < float(w) - 0.5 && uv.y < float(h) - 0.5;
}

// Entry of the packed taps for pixel uv (0 when uv is outside: never used).
uint tap_index(vec2 uv, uint w, uint h) {
    if (!inside(uv, w, h)) {
        return 0u;
    }
    return uint(floor(uv.y) + 1.0) * (w + 1u) + uint(floor(uv.x) + 1.0);
}

float bilinear(vec4 t, vec2 uv, uint w, uint h) {
    if (!inside(uv, w, h)) {
        return nan_value();
    }
    float au = uv.x - floor(uv.x);
    float av = uv.y - floor(uv.y);
    float top = t.x + (t.y - t.x) * au;
    float bottom = t.z + (t.w - t.z) * au;
    return top + (bottom - top) * av;
}

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.entries) {
        return;
    }
    vec4 v[8];
    if (CAMS > 0u) {
        vec4 a = lut0[2u * i];
        vec4 b = lut0[2u * i + 1u];
        uint w = pc.size[0].x;
        uint h = pc.size[0].y;
        v[0] = vec4(bilinear(taps0[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps0[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps0[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps0[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 1u) {
        vec4 a = lut1[2u * i];
        vec4 b = lut1[2u * i + 1u];
        uint w = pc.size[1].x;
        uint h = pc.size[1].y;
        v[1] = vec4(bilinear(taps1[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps1[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps1[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps1[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 2u) {
        vec4 a = lut2[2u * i];
        vec4 b = lut2[2u * i + 1u];
        uint w = pc.size[2].x;
        uint h = pc.size[2].y;
        v[2] = vec4(bilinear(taps2[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps2[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps2[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps2[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 3u) {
        vec4 a = lut3[2u * i];
        vec4 b = lut3[2u * i + 1u];
        uint w = pc.size[3].x;
        uint h = pc.size[3].y;
        v[3] = vec4(bilinear(taps3[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps3[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps3[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps3[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 4u) {
        vec4 a = lut4[2u * i];
        vec4 b = lut4[2u * i + 1u];
        uint w = pc.size[4].x;
        uint h = pc.size[4].y;
        v[4] = vec4(bilinear(taps4[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps4[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps4[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps4[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 5u) {
        vec4 a = lut5[2u * i];
        vec4 b = lut5[2u * i + 1u];
        uint w = pc.size[5].x;
        uint h = pc.size[5].y;
        v[5] = vec4(bilinear(taps5[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps5[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps5[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps5[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 6u) {
        vec4 a = lut6[2u * i];
        vec4 b = lut6[2u * i + 1u];
        uint w = pc.size[6].x;
        uint h = pc.size[6].y;
        v[6] = vec4(bilinear(taps6[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps6[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps6[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps6[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    if (CAMS > 7u) {
        vec4 a = lut7[2u * i];
        vec4 b = lut7[2u * i + 1u];
        uint w = pc.size[7].x;
        uint h = pc.size[7].y;
        v[7] = vec4(bilinear(taps7[tap_index(a.xy, w, h)], a.xy, w, h),
                     bilinear(taps7[tap_index(a.zw, w, h)], a.zw, w, h),
                     bilinear(taps7[tap_index(b.xy, w, h)], b.xy, w, h),
                     bilinear(taps7[tap_index(b.zw, w, h)], b.zw, w, h));
    }
    vec4 sum = vec4(0.0);
    vec4 pairs = vec4(0.0);
    [[unroll]] for (uint a = 0u; a < CAMS; ++a) {
        [[unroll]] for (uint b = a + 1u; b < CAMS; ++b) {
            bvec4 ok = not(bvec4(isnan(v[a]).x || isnan(v[b]).x, isnan(v[a]).y || isnan(v[b]).y,
                                 isnan(v[a]).z || isnan(v[b]).z, isnan(v[a]).w || isnan(v[b]).w));
            vec4 d = min(abs(v[a] - v[b]), vec4(pc.truncation));
            sum += mix(vec4(0.0), d, ok);
            pairs += mix(vec4(0.0), vec4(1.0), ok);
        }
    }
    vec4 c = mix(sum / pairs, vec4(pc.invalid_cost), equal(pairs, vec4(0.0)));
    uint d0 = 4u * (i % NC);
    float inf = uintBitsToFloat(0x7f800000u);
    c = mix(c, vec4(inf), greaterThanEqual(uvec4(d0) + uvec4(0u, 1u, 2u, 3u), uvec4(pc.count)));
    cost[pc.out_offset + i] = c;
}
