// Sweep lookup table of one OCam camera (twin of core::sweep::lookup), in
// the GPU's ray-major layout: entry i = (ray − first_ray)·n4 + n of the
// chunk of rays first_ray .. first_ray + rays (ray = y·W + x) is the pixel
// (col, row) of ray (x, y) on sphere n, or (NaN, NaN) (also for the padding
// hypotheses n ≥ count).
#version 450
layout(local_size_x = 64) in;

// cam: [0..9) R_cam_rig row-major, [9..12) R_cam_rig·t_rig_cam,
// [12] centre row, [13] centre col, [14..17) affine c d e, [17] width,
// [18] height, [19] max_fov/2, [20..44) poly, [44..68) inv_poly.
layout(std430, binding = 0) readonly buffer Cam { float cam[]; };
layout(std430, binding = 1) writeonly buffer Lut { vec2 lut[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint first_ray;
    uint rays;
    uint count;
    uint n4;
    float inv_min;
    float inv_step;
    float max_lat;
    uint n_poly;
    uint n_inv;
} pc;

float nan_value() { return uintBitsToFloat(0x7fc00000u); }

void main() {
    uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
    if (i >= pc.rays * pc.n4) {
        return;
    }
    uint n = i % pc.n4;
    uint rid = pc.first_ray + i / pc.n4;
    uint x = rid % pc.width;
    uint y = rid / pc.width;
    if (n >= pc.count) {
        lut[i] = vec2(nan_value());
        return;
    }

    float lam = 6.28318530718 * float(x) / float(pc.width) - 3.14159265359;
    float halfh = (float(pc.height) - 1.0) * 0.5;
    float phi = (float(y) - halfh) / halfh * pc.max_lat;
    vec3 ray = vec3(cos(phi) * sin(lam), sin(phi), cos(phi) * cos(lam));
    float inv = pc.inv_min + float(n) * pc.inv_step;
    mat3 R = mat3(cam[0], cam[3], cam[6], cam[1], cam[4], cam[7], cam[2], cam[5], cam[8]);
    vec3 tc = vec3(cam[9], cam[10], cam[11]);
    vec3 p = R * ray - inv * tc;

    vec2 invalid = vec2(nan_value());
    float rxy = length(p.xy);
    if (!(dot(p, p) > 0.0) || !(atan(rxy, p.z) <= cam[19])) {
        lut[i] = invalid;
        return;
    }
    // OCamCalib frame: xs along rows, ys along columns, zs into the lens.
    float xs = p.y;
    float ys = p.x;
    float zs = -p.z;
    float theta = atan(zs, rxy);
    float s = sin(theta);
    float c = cos(theta);
    float rho = 0.0;
    for (int k = int(pc.n_inv) - 1; k >= 0; --k) {
        rho = rho * theta + cam[44 + k];
    }
    rho = max(rho, 0.0);
    bool converged = false;
    float df = 1.0;
    for (int it = 0; it < 12; ++it) {
        float pv = 0.0;
        float dp = 0.0;
        for (int k = int(pc.n_poly) - 1; k >= 0; --k) {
            dp = dp * rho + pv;
            pv = pv * rho + cam[20 + k];
        }
        float f = pv * c - rho * s;
        df = dp * c - s;
        if (!(abs(df) > 1e-12)) {
            break;
        }
        float step = f / df;
        rho -= step;
        if (abs(step) <= 1e-4 * (1.0 + abs(rho))) {
            converged = true;
            break;
        }
    }
    float pv = 0.0;
    float dp = 0.0;
    for (int k = int(pc.n_poly) - 1; k >= 0; --k) {
        dp = dp * rho + pv;
        pv = pv * rho + cam[20 + k];
    }
    df = dp * c - s;
    float drho = (pv * s + rho * c) / df;
    if (!converged || !(rho >= 0.0) || !(drho > 0.0)) {
        lut[i] = invalid;
        return;
    }
    float a = 0.0;
    float b = 0.0;
    if (rxy > 0.0) {
        a = xs / rxy * rho;
        b = ys / rxy * rho;
    }
    float col = cam[16] * a + b + cam[13];
    float row = cam[14] * a + cam[15] * b + cam[12];
    if (col >= -0.5 && row >= -0.5 && col < cam[17] - 0.5 && row < cam[18] - 0.5) {
        lut[i] = vec2(col, row);
    } else {
        lut[i] = invalid;
    }
}
