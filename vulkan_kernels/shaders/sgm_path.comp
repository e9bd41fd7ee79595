// One SGM path direction, one invocation per line (twin of
// core::sweep::sgm::aggregate_path): L_r is kept in `scratch`
// ([d][line], then min_d L_r per line) and added into the aggregated volume.
// One dispatch runs the steps first_step .. end_step of every line, so that
// a line's work can be split over several dispatches (lavapipe stops a loop
// after 65535 iterations of an invocation; the host keeps
// (steps per dispatch) x (count + 1) below that).
#version 450
layout(local_size_x = 32) in;

layout(std430, binding = 0) readonly buffer Cost { float cost[]; };
layout(std430, binding = 1) buffer Agg { float agg[]; };
layout(std430, binding = 2) buffer Scratch { float lr[]; };

layout(push_constant) uniform Push {
    uint width;
    uint height;
    uint count;
    int dx;
    int dy;
    uint warmup;
    float p1;
    float p2;
    uint lines;
    uint first_step;
    uint end_step;
} pc;

void main() {
    uint line = gl_GlobalInvocationID.x;
    if (line >= pc.lines) {
        return;
    }
    float inf = uintBitsToFloat(0x7f800000u);
    uint hw = pc.width * pc.height;
    int w = int(pc.width);
    int warm = int(min(pc.warmup, pc.width));
    uint steps = pc.dy == 0 ? pc.width + uint(warm) : pc.height;
    uint min_at = pc.count * pc.lines + line;
    float minp = pc.first_step == 0u ? 0.0 : lr[min_at];
    uint end = min(pc.end_step, steps);
    for (uint st = pc.first_step; st < end; ++st) {
        uint x;
        uint y;
        bool acc = true;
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
        uint p = y * pc.width + x;
        float newmin = inf;
        if (st == 0u) {
            for (uint d = 0u; d < pc.count; ++d) {
                float v = cost[d * hw + p];
                lr[d * pc.lines + line] = v;
                newmin = min(newmin, v);
                if (acc) {
                    agg[d * hw + p] += v;
                }
            }
        } else {
            float prev = inf;
            float m = minp;
            for (uint d = 0u; d < pc.count; ++d) {
                float old = lr[d * pc.lines + line];
                float up = d + 1u < pc.count ? lr[(d + 1u) * pc.lines + line] : inf;
                float best = min(min(old, min(prev, up) + pc.p1), m + pc.p2);
                float v = cost[d * hw + p] + best - m;
                prev = old;
                lr[d * pc.lines + line] = v;
                newmin = min(newmin, v);
                if (acc) {
                    agg[d * hw + p] += v;
                }
            }
        }
        minp = newmin;
    }
    lr[min_at] = minp;
}
