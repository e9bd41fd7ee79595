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

// Camera K's four samples of entry i: V = the bilinear values, OK = 1 where
// the lookup pixel is inside the image (NaN lookups are outside). Outside
// samples read tap 0 (finite) and never count; an invocation whose four
// samples are all outside skips the taps (lavapipe then skips the fetches
// where a whole SIMD group is outside). Same arithmetic as
// core::sweep::warp::sample_bilinear. (Written out per camera: lavapipe
// handles arrays of vectors indexed in loops through memory.)
#define SAMPLE(LUT, TAPS, K, V, OK)                                              \
    vec4 V = vec4(0.0);                                                          \
    vec4 OK = vec4(0.0);                                                         \
    if (CAMS > K) {                                                              \
        vec4 la = texelFetch(LUT, int(2u * i));                                  \
        vec4 lb = texelFetch(LUT, int(2u * i + 1u));                             \
        vec4 u = vec4(la.x, la.z, lb.x, lb.z);                                   \
        vec4 v = vec4(la.y, la.w, lb.y, lb.w);                                   \
        vec2 lim = vec2(pc.size[K]) - 0.5;                                       \
        uvec4 in4 = uvec4(greaterThanEqual(u, vec4(-0.5)))                       \
            * uvec4(greaterThanEqual(v, vec4(-0.5)))                             \
            * uvec4(lessThan(u, vec4(lim.x))) * uvec4(lessThan(v, vec4(lim.y))); \
        OK = vec4(in4);                                                          \
        if (in4 != uvec4(0u)) {                                                  \
        vec4 fu = floor(u);                                                      \
        vec4 fv = floor(v);                                                      \
        vec4 au = u - fu;                                                        \
        vec4 av = v - fv;                                                        \
        ivec4 tap = ((ivec4(fv) + 1) * int(pc.size[K].x + 1u) + ivec4(fu) + 1)  \
            * ivec4(in4);                                                        \
        vec4 t0 = texelFetch(TAPS, tap.x);                                       \
        vec4 t1 = texelFetch(TAPS, tap.y);                                       \
        vec4 t2 = texelFetch(TAPS, tap.z);                                       \
        vec4 t3 = texelFetch(TAPS, tap.w);                                       \
        vec4 tx = vec4(t0.x, t1.x, t2.x, t3.x);                                  \
        vec4 ty = vec4(t0.y, t1.y, t2.y, t3.y);                                  \
        vec4 tz = vec4(t0.z, t1.z, t2.z, t3.z);                                  \
        vec4 tw = vec4(t0.w, t1.w, t2.w, t3.w);                                  \
        vec4 top = tx + (ty - tx) * au;                                          \
        vec4 bottom = tz + (tw - tz) * au;                                       \
        V = top + (bottom - top) * av;                                           \
        }                                                                        \
    }

// Adds the truncated difference of cameras A < B where both see the entry
// (adding an exact 0 elsewhere keeps the CPU's order of sums).
#define PAIR(VA, OKA, VB, OKB, B)                                                \
    if (CAMS > B) {                                                              \
        vec4 both = OKA * OKB;                                                   \
        sum += min(abs(VA - VB), vec4(pc.truncation)) * both;                    \
        pairs += both;                                                           \
    }

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.entries) {
        return;
    }
    SAMPLE(lut0, taps0, 0u, v0, k0)
    SAMPLE(lut1, taps1, 1u, v1, k1)
    SAMPLE(lut2, taps2, 2u, v2, k2)
    SAMPLE(lut3, taps3, 3u, v3, k3)
    SAMPLE(lut4, taps4, 4u, v4, k4)
    SAMPLE(lut5, taps5, 5u, v5, k5)
    SAMPLE(lut6, taps6, 6u, v6, k6)
    SAMPLE(lut7, taps7, 7u, v7, k7)
    vec4 sum = vec4(0.0);
    vec4 pairs = vec4(0.0);
    PAIR(v0, k0, v1, k1, 1u) PAIR(v0, k0, v2, k2, 2u) PAIR(v0, k0, v3, k3, 3u)
    PAIR(v0, k0, v4, k4, 4u) PAIR(v0, k0, v5, k5, 5u) PAIR(v0, k0, v6, k6, 6u)
    PAIR(v0, k0, v7, k7, 7u)
    PAIR(v1, k1, v2, k2, 2u) PAIR(v1, k1, v3, k3, 3u) PAIR(v1, k1, v4, k4, 4u)
    PAIR(v1, k1, v5, k5, 5u) PAIR(v1, k1, v6, k6, 6u) PAIR(v1, k1, v7, k7, 7u)
    PAIR(v2, k2, v3, k3, 3u) PAIR(v2, k2, v4, k4, 4u) PAIR(v2, k2, v5, k5, 5u)
    PAIR(v2, k2, v6, k6, 6u) PAIR(v2, k2, v7, k7, 7u)
    PAIR(v3, k3, v4, k4, 4u) PAIR(v3, k3, v5, k5, 5u) PAIR(v3, k3, v6, k6, 6u)
    PAIR(v3, k3, v7, k7, 7u)
    PAIR(v4, k4, v5, k5, 5u) PAIR(v4, k4, v6, k6, 6u) PAIR(v4, k4, v7, k7, 7u)
    PAIR(v5, k5, v6, k6, 6u) PAIR(v5, k5, v7, k7, 7u)
    PAIR(v6, k6, v7, k7, 7u)
    vec4 c = mix(sum / pairs, vec4(pc.invalid_cost), equal(pairs, vec4(0.0)));
    uint d0 = 4u * (i % NC);
    float inf = uintBitsToFloat(0x7f800000u);
    c = mix(c, vec4(inf), greaterThanEqual(uvec4(d0) + uvec4(0u, 1u, 2u, 3u), uvec4(pc.count)));
    cost[pc.out_offset + i] = c;
}
