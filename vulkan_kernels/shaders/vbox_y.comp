// Vertical box mean of the ray-major cost volume `[ray][hypothesis]` (NC
// vec4 per ray), the window shrinking at the top and bottom rows (twin of
// core::sweep::cost::box_filter_y on each hypothesis slice).
#version 450
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;

layout(std430, binding = 0) readonly buffer In { vec4 inv[]; };
layout(std430, binding = 1) writeonly buffer Out { vec4 outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint total; // vec4 entries
    uint radius;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.total) {
        return;
    }
    uint j = i % NC;
    uint ray = i / NC;
    uint x = ray % pc.width;
    uint y = ray / pc.width;
    uint y0 = y >= pc.radius ? y - pc.radius : 0u;
    uint y1 = min(y + pc.radius, pc.height - 1u);
    vec4 acc = vec4(0.0);
    for (uint yy = y0; yy <= y1; ++yy) {
        acc += inv[(yy * pc.width + x) * NC + j];
    }
    outv[i] = acc * (1.0 / float(y1 - y0 + 1u));
}
