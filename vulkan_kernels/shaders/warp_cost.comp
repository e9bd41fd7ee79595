// Warp and pointwise matching cost in one kernel (twin of
// core::sweep::warp::warp for every camera followed by
// core::sweep::cost::pointwise_cost; the warped values never leave
// registers; lookup tables and taps are read through texel views, a gather
// on lavapipe). One invocation computes 4 hypotheses of one ray: it reads each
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
layout(binding = 1) uniform samplerBuffer lut0;
layout(binding = 2) uniform samplerBuffer lut1;
layout(binding = 3) uniform samplerBuffer lut2;
layout(binding = 4) uniform samplerBuffer lut3;
layout(binding = 5) uniform samplerBuffer lut4;
layout(binding = 6) uniform samplerBuffer lut5;
layout(binding = 7) uniform samplerBuffer lut6;
layout(binding = 8) uniform samplerBuffer lut7;
layout(binding = 9) uniform samplerBuffer taps0;
layout(binding = 10) uniform samplerBuffer taps1;
layout(binding = 11) uniform samplerBuffer taps2;
layout(binding = 12) uniform samplerBuffer taps3;
layout(binding = 13) uniform samplerBuffer taps4;
layout(binding = 14) uniform samplerBuffer taps5;
layout(binding = 15) uniform samplerBuffer taps6;
layout(binding = 16) uniform samplerBuffer taps7;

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
        vec4 a = texelFetch(lut0, int(2u * i));
        vec4 b = texelFetch(lut0, int(2u * i + 1u));
        uint w = pc.size[0].x;
        uint h = pc.size[0].y;
        v[0] = vec4(bilinear(texelFetch(taps0, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps0, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps0, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps0, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 1u) {
        vec4 a = texelFetch(lut1, int(2u * i));
        vec4 b = texelFetch(lut1, int(2u * i + 1u));
        uint w = pc.size[1].x;
        uint h = pc.size[1].y;
        v[1] = vec4(bilinear(texelFetch(taps1, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps1, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps1, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps1, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 2u) {
        vec4 a = texelFetch(lut2, int(2u * i));
        vec4 b = texelFetch(lut2, int(2u * i + 1u));
        uint w = pc.size[2].x;
        uint h = pc.size[2].y;
        v[2] = vec4(bilinear(texelFetch(taps2, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps2, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps2, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps2, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 3u) {
        vec4 a = texelFetch(lut3, int(2u * i));
        vec4 b = texelFetch(lut3, int(2u * i + 1u));
        uint w = pc.size[3].x;
        uint h = pc.size[3].y;
        v[3] = vec4(bilinear(texelFetch(taps3, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps3, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps3, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps3, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 4u) {
        vec4 a = texelFetch(lut4, int(2u * i));
        vec4 b = texelFetch(lut4, int(2u * i + 1u));
        uint w = pc.size[4].x;
        uint h = pc.size[4].y;
        v[4] = vec4(bilinear(texelFetch(taps4, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps4, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps4, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps4, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 5u) {
        vec4 a = texelFetch(lut5, int(2u * i));
        vec4 b = texelFetch(lut5, int(2u * i + 1u));
        uint w = pc.size[5].x;
        uint h = pc.size[5].y;
        v[5] = vec4(bilinear(texelFetch(taps5, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps5, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps5, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps5, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 6u) {
        vec4 a = texelFetch(lut6, int(2u * i));
        vec4 b = texelFetch(lut6, int(2u * i + 1u));
        uint w = pc.size[6].x;
        uint h = pc.size[6].y;
        v[6] = vec4(bilinear(texelFetch(taps6, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps6, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps6, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps6, int(tap_index(b.zw, w, h))), b.zw, w, h));
    }
    if (CAMS > 7u) {
        vec4 a = texelFetch(lut7, int(2u * i));
        vec4 b = texelFetch(lut7, int(2u * i + 1u));
        uint w = pc.size[7].x;
        uint h = pc.size[7].y;
        v[7] = vec4(bilinear(texelFetch(taps7, int(tap_index(a.xy, w, h))), a.xy, w, h),
                     bilinear(texelFetch(taps7, int(tap_index(a.zw, w, h))), a.zw, w, h),
                     bilinear(texelFetch(taps7, int(tap_index(b.xy, w, h))), b.xy, w, h),
                     bilinear(texelFetch(taps7, int(tap_index(b.zw, w, h))), b.zw, w, h));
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
