// Bilinear warp of one camera's normalised image through its lookup table
// (twin of core::sweep::warp). NaN pixel -> NaN value.
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer Img { float img[]; };
layout(std430, binding = 1) readonly buffer Lut { vec2 lut[]; };
layout(std430, binding = 2) writeonly buffer Out { float outv[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint entries;
    uint out_offset;
} pc;

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.entries) {
        return;
    }
    vec2 uv = lut[i];
    float wf = float(pc.width);
    float hf = float(pc.height);
    if (!(uv.x >= -0.5 && uv.y >= -0.5 && uv.x < wf - 0.5 && uv.y < hf - 0.5)) {
        outv[pc.out_offset + i] = uintBitsToFloat(0x7fc00000u);
        return;
    }
    float fu = floor(uv.x);
    float fv = floor(uv.y);
    float au = uv.x - fu;
    float av = uv.y - fv;
    uint x0 = min(uint(max(fu, 0.0)), pc.width - 1u);
    uint y0 = min(uint(max(fv, 0.0)), pc.height - 1u);
    uint x1 = min(uint(max(fu + 1.0, 0.0)), pc.width - 1u);
    uint y1 = min(uint(max(fv + 1.0, 0.0)), pc.height - 1u);
    float p00 = img[y0 * pc.width + x0];
    float p01 = img[y0 * pc.width + x1];
    float p10 = img[y1 * pc.width + x0];
    float p11 = img[y1 * pc.width + x1];
    float top = p00 + (p01 - p00) * au;
    float bottom = p10 + (p11 - p10) * au;
    outv[pc.out_offset + i] = top + (bottom - top) * av;
}
