// A camera's features (C × Hf × Wf) sampled on one sweep sphere through its
// lookup table (twin of core::nn::feature_sweep::sweep_sphere): feature
// pixel = image pixel / 2, clamped into the map, bilinear as
// core::sweep::warp::sample_bilinear; an unseen (NaN) entry samples 0.
// Output C × rays, one invocation per entry.
#version 450
layout(local_size_x = 64) in;

layout(std430, binding = 0) readonly buffer F { float f[]; };
layout(std430, binding = 1) readonly buffer T { float table[]; };
layout(std430, binding = 2) writeonly buffer Out { float y[]; };

layout(push_constant) uniform Push {
    uint ch; uint fh; uint fw;
    uint rays;
    uint table_offset; // first float of the sphere in `table`
} pc;

void main() {
    uint p = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (p >= pc.ch * pc.rays) {
        return;
    }
    uint c = p / pc.rays;
    uint ray = p % pc.rays;
    float u = table[pc.table_offset + 2u * ray];
    float v = table[pc.table_offset + 2u * ray + 1u];
    if (isnan(u) || isnan(v)) {
        y[p] = 0.0;
        return;
    }
    u = clamp(u * 0.5, 0.0, float(pc.fw - 1u));
    v = clamp(v * 0.5, 0.0, float(pc.fh - 1u));
    int xi = int(floor(u));
    int yi = int(floor(v));
    float au = u - float(xi);
    float av = v - float(yi);
    uint x0 = uint(max(xi, 0));
    uint y0 = uint(max(yi, 0));
    uint x1 = min(uint(xi + 1), pc.fw - 1u);
    uint y1 = min(uint(yi + 1), pc.fh - 1u);
    uint base = c * pc.fh * pc.fw;
    float p00 = f[base + y0 * pc.fw + x0];
    float p01 = f[base + y0 * pc.fw + x1];
    float p10 = f[base + y1 * pc.fw + x0];
    float p11 = f[base + y1 * pc.fw + x1];
    float top = p00 + (p01 - p00) * au;
    float bottom = p10 + (p11 - p10) * au;
    y[p] = top + (bottom - top) * av;
}
