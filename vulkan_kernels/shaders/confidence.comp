// Per-ray confidence scaling of the ray-major cost volume `[ray][hypothesis]`
// (NC vec4 per ray; entries from `count` on are padding, +inf, left out of
// the minima and kept +inf), twin of core::sweep::confidence
// (ConfidenceParams::factor, the same f32 operations in the same order).
// One invocation per ray: the minimum m and its lowest index a, the
// minimum c2 more than `exclusion` hypotheses from a, then every cost of
// the ray times
//   f = clamp((poor - m) / (poor - good), floor, 1)
//       * (1 + peak_boost * max(0, 1 - m / c2))   (when c2 is finite and > 0).
// The volume is read through a texel view (binding 0, a gather on
// lavapipe) and written through a storage view (binding 1) of the same
// buffer; each invocation reads its whole ray before writing it.
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;

layout(binding = 0) uniform samplerBuffer costv;
layout(std430, binding = 1) buffer Cost { vec4 cost_out[]; };

layout(push_constant) uniform Push {
    uint rays;
    uint count;
    float good;
    float poor;
    float floor_f;
    float peak_boost;
    uint exclusion;
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.rays) {
        return;
    }
    uint base = p * NC;
    float inf = uintBitsToFloat(0x7f800000u);
    float m = inf;
    uint arg = 0u;
    for (uint j = 0u; j < NC; ++j) {
        vec4 a = texelFetch(costv, int(base + j));
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            uint d = 4u * j + c;
            if (d < pc.count && a[c] < m) {
                m = a[c];
                arg = d;
            }
        }
    }
    float c2 = inf;
    for (uint j = 0u; j < NC; ++j) {
        vec4 a = texelFetch(costv, int(base + j));
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            uint d = 4u * j + c;
            uint dist = d > arg ? d - arg : arg - d;
            if (d < pc.count && dist > pc.exclusion) {
                c2 = min(c2, a[c]);
            }
        }
    }
    // `precise`: no fused multiply-adds, the CPU's roundings.
    precise float f = clamp((pc.poor - m) / (pc.poor - pc.good), pc.floor_f, 1.0);
    if (!isinf(c2) && c2 > 0.0) {
        precise float g = 1.0 + pc.peak_boost * max(1.0 - m / c2, 0.0);
        f = f * g;
    }
    for (uint j = 0u; j < NC; ++j) {
        cost_out[base + j] = texelFetch(costv, int(base + j)) * f;
    }
}
