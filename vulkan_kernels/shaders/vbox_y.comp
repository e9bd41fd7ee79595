// Vertical box mean of the ray-major cost volume `[ray][hypothesis]` (NC
// vec4 per ray), the window shrinking at the top and bottom rows (twin of
// core::sweep::cost::box_filter_y on each hypothesis slice). One invocation
// slides down a whole column of one vec4 of hypotheses, keeping the window
// in registers: one load per output, and each output is the same in-order
// sum over the rows that exist as on the CPU.
// NORMALIZE = 1 (the local normalisation, NC = 1): instead of the means,
// write the normalised image (twin of core::sweep::normalize::local_value)
// from the means of (m·I, m·I², m) and the pixel's own (m, I) = planes.zw.
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 64) in;
layout(constant_id = 0) const uint NC = 48;
layout(constant_id = 1) const uint R = 2;   // window radius
layout(constant_id = 2) const uint NORMALIZE = 0;

layout(binding = 0) uniform samplerBuffer inv; // texel view: a gather on lavapipe
layout(std430, binding = 1) writeonly buffer Out { vec4 outv[]; };
layout(binding = 2) uniform samplerBuffer planes; // NORMALIZE: (m·I, m·I², m, I) per pixel
layout(std430, binding = 3) writeonly buffer Norm { float norm[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    float min_std;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    uint w = pc.width;
    uint h = pc.height;
    if (i >= w * NC) {
        return;
    }
    // i = x·NC + j: the ray-major offset of (x, j) in row 0.
    vec4 win[2u * R + 1u];
    // win[d] holds row y − R + d (zero outside the grid).
    [[unroll]] for (uint d = 0u; d < 2u * R; ++d) {
        int yy = int(d) - int(R) + 0;
        win[d + 1u] = (yy >= 0 && yy < int(h)) ? texelFetch(inv, int(uint(yy) * w * NC + i)) : vec4(0.0);
    }
    for (uint y = 0u; y < h; ++y) {
        [[unroll]] for (uint d = 0u; d < 2u * R; ++d) {
            win[d] = win[d + 1u];
        }
        uint yn = y + R;
        win[2u * R] = yn < h ? texelFetch(inv, int(yn * w * NC + i)) : vec4(0.0);
        uint y0 = y >= R ? y - R : 0u;
        uint y1 = min(y + R, h - 1u);
        vec4 acc = vec4(0.0);
        [[unroll]] for (uint d = 0u; d <= 2u * R; ++d) {
            int yy = int(y) - int(R) + int(d);
            if (yy >= 0 && yy < int(h)) {
                acc += win[d];
            }
        }
        vec4 b = acc * (1.0 / float(y1 - y0 + 1u));
        uint o = y * w * NC + i;
        if (NORMALIZE == 0u) {
            outv[o] = b;
        } else {
            vec4 p = texelFetch(planes, int(o));
            float bm = b.z;
            float r = 0.0;
            if (p.z != 0.0 && bm > 0.0) {
                float mean = b.x / bm;
                float var = max(b.y / bm - mean * mean, 0.0);
                r = (p.w - mean) / max(sqrt(var), pc.min_std);
            }
            norm[o] = r;
        }
    }
}
