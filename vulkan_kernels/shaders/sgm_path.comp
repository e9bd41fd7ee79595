// One SGM path direction, one invocation per line (twin of
// core::sweep::sgm::aggregate_path), on the ray-major volume layout
// `[ray][hypothesis]` (`ray = y·W + x`, hypotheses padded to NC·4 with +inf
// cost): a step reads the ray's cost as NC vec4 loads and updates its
// aggregated cost in place. L_r of the line's previous ray lives in
// registers (the hypothesis loop is unrolled over the specialization
// constant NC), so lavapipe's per-lane memory loops only touch the cost and
// the aggregate.
//
// One dispatch runs the steps first_step .. end_step of every line; between
// dispatches L_r and its minimum are kept in `state` ([line][NC + 1] vec4).
// (lavapipe stops a loop after 65535 iterations of an invocation; the host
// keeps the steps per dispatch below that.)
// first_path: store L_r instead of adding it (the aggregate starts at 0).
// last_path: instead of storing the aggregate, regress each ray's final
// aggregate in registers (the soft-argmin index and entropy confidence of
// regress.comp) and write the index and confidence maps.
#version 450
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = 8) in;
layout(constant_id = 0) const uint NC = 48;

// Reads go through texel views (on lavapipe a texel fetch is a plain gather;
// a storage-buffer load is a per-lane loop with bounds-check branches).
layout(binding = 0) uniform samplerBuffer cost;
layout(std430, binding = 1) writeonly buffer Agg { vec4 agg[]; };
layout(std430, binding = 2) buffer State { vec4 state[]; };
layout(binding = 3) uniform samplerBuffer agg_in; // the same buffer as Agg
layout(std430, binding = 4) writeonly buffer Index { float index_out[]; };
layout(std430, binding = 5) writeonly buffer Conf { float conf_out[]; };
// Edge-aware SGM: the guide image (edge_guide.comp), read when edge_alpha > 0.
layout(std430, binding = 6) readonly buffer Guide { float guide[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    int dx;
    int dy;
    uint warmup;
    float p1;
    float p2;
    uint lines;
    uint first_step;
    uint end_step;
    uint first_path;
    uint last_path;
    uint count;    // real hypotheses (regression)
    float inv_t;   // 1 / softmax temperature
    float ln_n;    // ln(count)
    uint window;   // regression: half-width of the expectation window (0 = all)
    float edge_alpha; // edge-aware jump penalty: max(p1, p2 / (1 + α|G(p) − G(q)|))
} pc;

float hmin(vec4 v) { return min(min(v.x, v.y), min(v.z, v.w)); }

// Soft-argmin regression of one ray's final aggregate (regress.comp's arithmetic).
void regress(uint ray, vec4 a[NC]) {
    float m = uintBitsToFloat(0x7f800000u);
    float am = 0.0; // arg-min: the lowest index among equal minima
    bool bad = false;
    [[unroll]] for (uint j = 0u; j < NC; ++j) {
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            if (4u * j + c < pc.count) {
                float v = a[j][c];
                bad = bad || isnan(v);
                if (v < m) {
                    m = v;
                    am = float(4u * j + c);
                }
            }
        }
    }
    if (bad || isinf(m)) {
        index_out[ray] = uintBitsToFloat(0x7fc00000u);
        conf_out[ray] = 0.0;
        return;
    }
    // z, es over all hypotheses (entropy); zw, ws over the window around
    // the arg-min (the expectation), all hypotheses when window = 0.
    float z = 0.0;
    float zw = 0.0;
    float ws = 0.0;
    float es = 0.0;
    float win = float(pc.window);
    [[unroll]] for (uint j = 0u; j < NC; ++j) {
        vec4 e4 = (a[j] - m) * pc.inv_t;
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
    index_out[ray] = ws / zw;
    float entropy = log(z) + es * zi;
    conf_out[ray] = clamp(1.0 - entropy / pc.ln_n, 0.0, 1.0);
}

// Adds L (or stores it, on the first path) into the aggregate of the ray at
// `base`, or regresses the ray on the last path.
void accumulate(uint base, vec4 L[NC]) {
    if (pc.last_path != 0u) {
        vec4 a[NC];
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            a[j] = pc.first_path != 0u ? L[j] : texelFetch(agg_in, int(base + j)) + L[j];
        }
        regress(base / NC, a);
    } else if (pc.first_path != 0u) {
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            agg[base + j] = L[j];
        }
    } else {
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            agg[base + j] = texelFetch(agg_in, int(base + j)) + L[j];
        }
    }
}

// Ray of `line` at step `st` (and whether the step accumulates).
uint ray_at(uint line, uint st, int warm, out bool acc) {
    int w = int(pc.width);
    uint x;
    uint y;
    acc = true;
    if (pc.dy == 0) {
        int s = int(st) - warm;
        int xi = pc.dx > 0 ? s : w - 1 - s;
        x = uint(((xi % w) + w) % w);
        y = line;
        acc = s >= 0;
    } else {
        y = pc.dy > 0 ? st : pc.height - 1u - st;
        int xi = int(line) + pc.dx * int(st);
        x = uint(((xi % w) + w) % w);
    }
    return y * pc.width + x;
}

void main() {
    uint line = gl_GlobalInvocationID.x;
    if (line >= pc.lines) {
        return;
    }
    float inf = uintBitsToFloat(0x7f800000u);
    int warm = pc.dy == 0 ? int(min(pc.warmup, pc.width)) : 0;
    uint steps = pc.dy == 0 ? pc.width + uint(warm) : pc.height;
    uint end = min(pc.end_step, steps);
    uint sbase = line * (NC + 1u);
    vec4 L[NC];
    float minp;
    uint st = pc.first_step;
    if (st == 0u) {
        bool acc;
        uint base = ray_at(line, 0u, warm, acc) * NC;
        float nm = inf;
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            vec4 c = texelFetch(cost, int(base + j));
            L[j] = c;
            nm = min(nm, hmin(c));
        }
        if (acc) {
            accumulate(base, L);
        }
        minp = nm;
        st = 1u;
    } else {
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            L[j] = state[sbase + j];
        }
        minp = state[sbase + NC].x;
    }
    vec4 p1 = vec4(pc.p1);
    for (; st < end; ++st) {
        bool acc;
        uint ray = ray_at(line, st, warm, acc);
        uint base = ray * NC;
        float p2 = pc.p2;
        if (pc.edge_alpha > 0.0) {
            bool unused;
            uint q = ray_at(line, st - 1u, warm, unused);
            p2 = max(pc.p2 / (1.0 + pc.edge_alpha * abs(guide[ray] - guide[q])), pc.p1);
        }
        vec4 mp = vec4(minp + p2);
        vec4 m = vec4(minp);
        float prev = inf;
        float nm = inf;
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            vec4 old = L[j];
            float upn = j + 1u < NC ? L[j + 1u].x : inf;
            vec4 up = vec4(old.yzw, upn);
            vec4 pr = vec4(prev, old.xyz);
            vec4 best = min(min(old, min(pr, up) + p1), mp);
            vec4 v = texelFetch(cost, int(base + j)) + best - m;
            prev = old.w;
            L[j] = v;
            nm = min(nm, hmin(v));
        }
        minp = nm;
        if (acc) {
            accumulate(base, L);
        }
    }
    if (end < steps) {
        [[unroll]] for (uint j = 0u; j < NC; ++j) {
            state[sbase + j] = L[j];
        }
        state[sbase + NC] = vec4(minp);
    }
}
