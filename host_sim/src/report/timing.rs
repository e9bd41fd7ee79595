//! Where the time went and how the tracking fared: the table of time per
//! stage with a bar per stage, the counts of tracking states, and a strip
//! of one cell per frame set coloured by its state.

use super::data::{ReportPose, TrackingState};
use super::html::{escape, format_number};
use std::fmt::Write;

/// The colour a tracking state is drawn in.
pub fn state_colour(state: TrackingState) -> &'static str {
    match state {
        TrackingState::Tracking => "#3a3",
        TrackingState::Initializing => "#e90",
        TrackingState::Lost => "#d22",
    }
}

/// The `<table>` of `stages` (`(stage, ms per frame set)`): name, time and
/// a bar as long as the time over the longest stage's. Non-finite or
/// negative times show as `n/a` with no bar.
pub fn stage_table(stages: &[(String, f64)]) -> String {
    if stages.is_empty() {
        return "<p class=\"none\">no stage times</p>".into();
    }
    let longest = stages
        .iter()
        .map(|s| s.1)
        .filter(|t| t.is_finite() && *t > 0.0)
        .fold(0.0, f64::max);
    let mut s = String::from(
        "<table class=\"stages\"><thead><tr><th>stage</th><th>ms per frame set</th><th></th></tr></thead><tbody>",
    );
    for (name, ms) in stages {
        let share = if ms.is_finite() && *ms >= 0.0 && longest > 0.0 {
            100.0 * ms / longest
        } else {
            0.0
        };
        let _ = write!(
            s,
            "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"bar\"><div style=\"width:{share:.1}%\"></div></td></tr>",
            escape(name),
            if ms.is_finite() && *ms >= 0.0 {
                format_number(*ms)
            } else {
                "n/a".into()
            }
        );
    }
    s.push_str("</tbody></table>");
    s
}

/// How many frame sets ended in each state: `[tracking, initializing,
/// lost]`.
pub fn state_counts(trajectory: &[ReportPose]) -> [usize; 3] {
    let mut n = [0; 3];
    for p in trajectory {
        n[match p.state {
            TrackingState::Tracking => 0,
            TrackingState::Initializing => 1,
            TrackingState::Lost => 2,
        }] += 1;
    }
    n
}

/// The tracking-state summary: the counts, and an SVG strip 800 pixels
/// wide with one cell per frame set (runs of one state are one
/// rectangle, so thousands of frame sets stay small).
pub fn state_strip(trajectory: &[ReportPose]) -> String {
    let [tracking, initializing, lost] = state_counts(trajectory);
    let mut s = String::new();
    let _ = write!(
        s,
        "<p class=\"states\">{} frame sets: <span style=\"color:{}\">■</span> tracking {tracking}, <span style=\"color:{}\">■</span> initializing {initializing}, <span style=\"color:{}\">■</span> lost {lost}</p>",
        trajectory.len(),
        state_colour(TrackingState::Tracking),
        state_colour(TrackingState::Initializing),
        state_colour(TrackingState::Lost),
    );
    if trajectory.is_empty() {
        return s;
    }
    let width = 800.0;
    let cell = width / trajectory.len() as f64;
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" class="state-strip" width="{width}" height="14" viewBox="0 0 {width} 14"><title>tracking state per frame set</title>"#
    );
    let mut start = 0;
    while start < trajectory.len() {
        let state = trajectory[start].state;
        let mut end = start + 1;
        while end < trajectory.len() && trajectory[end].state == state {
            end += 1;
        }
        let _ = write!(
            s,
            r#"<rect x="{:.2}" y="0" width="{:.2}" height="14" fill="{}"><title>frames {}–{}: {}</title></rect>"#,
            start as f64 * cell,
            (end - start) as f64 * cell,
            state_colour(state),
            start,
            end - 1,
            state.name()
        );
        start = end;
    }
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poses(states: &[TrackingState]) -> Vec<ReportPose> {
        states
            .iter()
            .map(|&state| ReportPose {
                t: 0.0,
                position: [0.0; 3],
                keyframe: false,
                state,
            })
            .collect()
    }

    #[test]
    fn bars_are_shares_of_the_longest_stage() {
        let stages = vec![
            ("klt <fast>".to_string(), 5.0),
            ("depth".to_string(), 20.0),
            ("broken".to_string(), f64::NAN),
        ];
        let html = stage_table(&stages);
        assert!(html.contains("width:25.0%") && html.contains("width:100.0%"));
        assert!(html.contains("klt &lt;fast&gt;") && !html.contains("<fast>"));
        assert!(html.contains("n/a") && html.contains("width:0.0%"));
        assert!(stage_table(&[]).contains("no stage times"));
        assert!(stage_table(&[("zero".into(), 0.0)]).contains("width:0.0%"));
    }

    #[test]
    fn states_are_counted_and_runs_drawn_once() {
        use TrackingState::*;
        let trajectory = poses(&[
            Initializing,
            Tracking,
            Tracking,
            Lost,
            Initializing,
            Tracking,
        ]);
        assert_eq!(state_counts(&trajectory), [3, 2, 1]);
        let strip = state_strip(&trajectory);
        assert_eq!(strip.matches("<rect").count(), 5);
        assert!(strip.contains("frames 1–2: tracking"));
        assert!(strip.contains("tracking 3, ") && strip.contains("lost 1"));
        assert!(!state_strip(&[]).contains("<svg"));
    }
}
