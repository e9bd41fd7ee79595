// Soft-argmin regression and entropy confidence per ray (twin of
// core::sweep::regression::regress_rows, RegressionParams::window included) on the ray-major volume layout
// `[ray][hypothesis]` (NC vec4 per ray; entries from `count` on are padding
// and ignored). Two passes over the ray's hypotheses, each streaming its
// vec4 through texel fetches (no per-ray array: lavapipe keeps arrays
// indexed in loops in memory): the minimum and its index, then the sums in
// the order of the CPU.
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;

layout(binding = 0) uniform samplerBuffer agg; // texel view: a gather on lavapipe
layout(std430, binding = 1) writeonly buffer Index { float index_out[]; };
layout(std430, binding = 2) writeonly buffer Conf { float conf_out[]; };

layout(push_constant) uniform Push {
    uint rays;
    uint count;
    float inv_t;
    float ln_n;
    uint window;  // half-width of the expectation window (0 = all)
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.rays) {
        return;
    }
    uint base = p * NC;
    float m = uintBitsToFloat(0x7f800000u);
    float am = 0.0; // arg-min: the lowest index among equal minima
    bool bad = false;
    for (uint j = 0u; j < NC; ++j) {
        vec4 a = texelFetch(agg, int(base + j));
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            if (4u * j + c < pc.count) {
                float v = a[c];
                bad = bad || isnan(v);
                if (v < m) {
                    m = v;
                    am = float(4u * j + c);
                }
            }
        }
    }
    if (bad || isinf(m)) {
        index_out[p] = uintBitsToFloat(0x7fc00000u);
        conf_out[p] = 0.0;
        return;
    }
    // z, es over all hypotheses (entropy); zw, ws over the window around
    // the arg-min (the expectation), all hypotheses when window = 0.
    float z = 0.0;
    float zw = 0.0;
    float ws = 0.0;
    float es = 0.0;
    float win = float(pc.window);
    for (uint j = 0u; j < NC; ++j) {
        vec4 e4 = (texelFetch(agg, int(base + j)) - m) * pc.inv_t;
        vec4 ex = exp(-e4);
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            uint d = 4u * j + c;
            if (d < pc.count) {
                z += ex[c];
                es += e4[c] * ex[c];
                if (pc.window == 0u || abs(float(d) - am) <= win) {
                    ws += float(d) * ex[c];
                    zw += ex[c];
                }
            }
        }
    }
    float zi = 1.0 / z;
    index_out[p] = ws / zw;
    float entropy = log(z) + es * zi;
    conf_out[p] = clamp(1.0 - entropy / pc.ln_n, 0.0, 1.0);
}
