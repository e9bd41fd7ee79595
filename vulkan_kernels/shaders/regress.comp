// Soft-argmin regression and entropy confidence per ray (twin of
// core::sweep::regression::regress_rows).
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Agg { float agg[]; };
layout(std430, binding = 1) writeonly buffer Index { float index_out[]; };
layout(std430, binding = 2) writeonly buffer Conf { float conf_out[]; };

layout(push_constant) uniform Push {
    uint rays;
    uint count;
    float inv_t;
    float ln_n;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.rays) {
        return;
    }
    float m = uintBitsToFloat(0x7f800000u);
    bool bad = false;
    for (uint d = 0u; d < pc.count; ++d) {
        float v = agg[d * pc.rays + p];
        bad = bad || isnan(v);
        m = min(m, v);
    }
    if (bad || isinf(m)) {
        index_out[p] = uintBitsToFloat(0x7fc00000u);
        conf_out[p] = 0.0;
        return;
    }
    float z = 0.0;
    float ws = 0.0;
    float es = 0.0;
    for (uint d = 0u; d < pc.count; ++d) {
        float a = (agg[d * pc.rays + p] - m) * pc.inv_t;
        float e = exp(-a);
        z += e;
        ws += float(d) * e;
        es += a * e;
    }
    float zi = 1.0 / z;
    index_out[p] = ws * zi;
    float entropy = log(z) + es * zi;
    conf_out[p] = clamp(1.0 - entropy / pc.ln_n, 0.0, 1.0);
}
