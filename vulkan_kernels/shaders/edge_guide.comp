// Guide image of edge-aware SGM (twin of core::sweep::sgm::edge_guide):
// for each ray of one lookup-table chunk, d^ = the arg-min over hypotheses
// of the (filtered) ray-major cost (the lowest index among equal minima)
// and G = the mean of the cameras' warped values at d^ that are not NaN
// (warped as in warp_cost.comp; 0 when none is).
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;   // vec4 hypothesis chunks per ray
layout(constant_id = 1) const uint CAMS = 4;  // cameras (bindings of absent ones are unused)

layout(std430, binding = 0) writeonly buffer Guide { float guide[]; };
layout(binding = 1) uniform samplerBuffer cost;
layout(binding = 2) uniform samplerBuffer lut0;
layout(binding = 3) uniform samplerBuffer lut1;
layout(binding = 4) uniform samplerBuffer lut2;
layout(binding = 5) uniform samplerBuffer lut3;
layout(binding = 6) uniform samplerBuffer lut4;
layout(binding = 7) uniform samplerBuffer lut5;
layout(binding = 8) uniform samplerBuffer lut6;
layout(binding = 9) uniform samplerBuffer lut7;
layout(binding = 10) uniform samplerBuffer taps0;
layout(binding = 11) uniform samplerBuffer taps1;
layout(binding = 12) uniform samplerBuffer taps2;
layout(binding = 13) uniform samplerBuffer taps3;
layout(binding = 14) uniform samplerBuffer taps4;
layout(binding = 15) uniform samplerBuffer taps5;
layout(binding = 16) uniform samplerBuffer taps6;
layout(binding = 17) uniform samplerBuffer taps7;

layout(push_constant) uniform Push {
    uvec2 size[8];      // camera image (width, height)
    uint rays;          // rays of this chunk
    uint first_ray;     // the chunk's first ray
    uint count;         // real hypotheses
} pc;

float nan_value() { return uintBitsToFloat(0x7fc00000u); }

bool inside(vec2 uv, uint w, uint h) {
    return uv.x >= -0.5 && uv.y >= -0.5 && uv.x < float(w) - 0.5 && uv.y < float(h) - 0.5;
}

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
    uint r = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (r >= pc.rays) {
        return;
    }
    uint ray = pc.first_ray + r;
    float best = uintBitsToFloat(0x7f800000u);
    uint arg = 0u;
    [[unroll]] for (uint j = 0u; j < NC; ++j) {
        vec4 c4 = texelFetch(cost, int(ray * NC + j));
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            if (4u * j + c < pc.count && c4[c] < best) {
                best = c4[c];
                arg = 4u * j + c;
            }
        }
    }
    // Lookup entry (ray, d^) of the chunk, as vec2 units of the vec4 texels.
    uint e = r * NC * 4u + arg;
    float sum = 0.0;
    uint n = 0u;
    if (CAMS > 0u) {
        vec4 t = texelFetch(lut0, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[0].x;
        uint h = pc.size[0].y;
        float v = bilinear(texelFetch(taps0, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 1u) {
        vec4 t = texelFetch(lut1, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[1].x;
        uint h = pc.size[1].y;
        float v = bilinear(texelFetch(taps1, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 2u) {
        vec4 t = texelFetch(lut2, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[2].x;
        uint h = pc.size[2].y;
        float v = bilinear(texelFetch(taps2, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 3u) {
        vec4 t = texelFetch(lut3, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[3].x;
        uint h = pc.size[3].y;
        float v = bilinear(texelFetch(taps3, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 4u) {
        vec4 t = texelFetch(lut4, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[4].x;
        uint h = pc.size[4].y;
        float v = bilinear(texelFetch(taps4, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 5u) {
        vec4 t = texelFetch(lut5, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[5].x;
        uint h = pc.size[5].y;
        float v = bilinear(texelFetch(taps5, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 6u) {
        vec4 t = texelFetch(lut6, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[6].x;
        uint h = pc.size[6].y;
        float v = bilinear(texelFetch(taps6, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    if (CAMS > 7u) {
        vec4 t = texelFetch(lut7, int(e / 2u));
        vec2 uv = (e & 1u) == 0u ? t.xy : t.zw;
        uint w = pc.size[7].x;
        uint h = pc.size[7].y;
        float v = bilinear(texelFetch(taps7, int(tap_index(uv, w, h))), uv, w, h);
        if (!isnan(v)) {
            sum += v;
            n += 1u;
        }
    }
    guide[ray] = n == 0u ? 0.0 : sum / float(n);
}
