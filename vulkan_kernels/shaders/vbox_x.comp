// Horizontal box mean of the ray-major cost volume `[ray][hypothesis]`
// (NC vec4 per ray) with wrap-around in longitude (twin of
// core::sweep::cost::box_filter_x on each hypothesis slice). One invocation
// slides along a whole row of one vec4 of hypotheses, keeping the window in
// registers: one load per output, and each output is the same in-order sum
// of 2R+1 terms as on the CPU.
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;
layout(constant_id = 1) const uint R = 2;   // window radius

layout(binding = 0) uniform samplerBuffer inv; // texel view: a gather on lavapipe
layout(std430, binding = 1) writeonly buffer Out { vec4 outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.height * NC) {
        return;
    }
    uint j = i % NC;
    uint row = (i / NC) * pc.width;
    uint w = pc.width;
    vec4 win[2u * R + 1u];
    // Window of output 0: columns −R .. R (wrapping).
    [[unroll]] for (uint d = 0u; d < 2u * R; ++d) {
        win[d + 1u] = texelFetch(inv, int((row + (w + d - R) % w) * NC + j));
    }
    float inv_n = 1.0 / float(2u * R + 1u);
    // Column entering the window, (x + R) mod w, kept without a division
    // (lavapipe divides lane by lane).
    uint xn = R % w;
    for (uint x = 0u; x < w; ++x) {
        [[unroll]] for (uint d = 0u; d < 2u * R; ++d) {
            win[d] = win[d + 1u];
        }
        win[2u * R] = texelFetch(inv, int((row + xn) * NC + j));
        xn = xn + 1u == w ? 0u : xn + 1u;
        vec4 s = vec4(0.0);
        [[unroll]] for (uint d = 0u; d <= 2u * R; ++d) {
            s += win[d];
        }
        outv[(row + x) * NC + j] = s * inv_n;
    }
}
