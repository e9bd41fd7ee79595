//! TUM trajectories: one pose per line, `t x y z qx qy qz qw` (rig→world,
//! metres; the quaternion is Hamilton, `qw` last); `#` starts a comment.

use nalgebra::{Quaternion, UnitQuaternion};
use omnislam_core::math::{Se3, So3, Vector3};
use std::io::Write;
use std::path::Path;

/// One timestamped pose `T_world_rig`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TumPose {
    /// Timestamp, seconds.
    pub t: f64,
    /// Rig→world pose.
    pub T_world_rig: Se3,
}

/// Errors of TUM I/O.
#[derive(Debug, thiserror::Error)]
pub enum TumError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A line is not 8 finite numbers or has a zero quaternion.
    #[error("{path}:{line}: {what}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        what: String,
    },
}

/// The fields of a line, in order.
const FIELDS: [&str; 8] = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"];

/// Rotation of the quaternion `(x, y, z, w)` (normalised here).
fn rotation_of(qx: f64, qy: f64, qz: f64, qw: f64) -> Option<So3> {
    let n = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
    if !(n > 1e-12 && n.is_finite()) {
        return None;
    }
    Some(So3::from_quaternion(UnitQuaternion::new_unchecked(
        Quaternion::new(qw / n, qx / n, qy / n, qz / n),
    )))
}

/// Parses TUM text (see the module doc); `origin` names it in errors,
/// with the line and, for a value that is not a finite number (NaN and
/// infinities are refused), the field.
pub fn parse_tum(text: &str, origin: &str) -> Result<Vec<TumPose>, TumError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |what: String| TumError::Parse {
            path: origin.to_string(),
            line: i + 1,
            what,
        };
        let tokens: Vec<&str> = line.split_whitespace().collect();
        if tokens.len() != 8 {
            return Err(err(format!("expected 8 numbers, found {}", tokens.len())));
        }
        let mut v = [0.0f64; 8];
        for ((slot, tok), name) in v.iter_mut().zip(&tokens).zip(FIELDS) {
            *slot = tok
                .parse::<f64>()
                .map_err(|e| err(format!("field {name} `{tok}`: {e}")))?;
            if !slot.is_finite() {
                return Err(err(format!("field {name} is `{tok}`, not a finite number")));
            }
        }
        let rot =
            rotation_of(v[4], v[5], v[6], v[7]).ok_or_else(|| err("zero quaternion".into()))?;
        out.push(TumPose {
            t: v[0],
            T_world_rig: Se3::new(rot, Vector3::new(v[1], v[2], v[3])),
        });
    }
    Ok(out)
}

/// Reads a TUM trajectory file.
pub fn read_tum(path: &Path) -> Result<Vec<TumPose>, TumError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| TumError::Io {
        path: p.clone(),
        source,
    })?;
    parse_tum(&text, &p)
}

/// Formats poses as TUM text (9 significant decimals).
pub fn format_tum(poses: &[TumPose]) -> String {
    let mut s = String::new();
    for p in poses {
        let t = p.T_world_rig.translation;
        let q = p.T_world_rig.rotation.quaternion();
        s.push_str(&format!(
            "{:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}\n",
            p.t, t.x, t.y, t.z, q.i, q.j, q.k, q.w
        ));
    }
    s
}

/// Writes poses to a TUM file.
pub fn write_tum(path: &Path, poses: &[TumPose]) -> Result<(), TumError> {
    let p = path.display().to_string();
    let io = |source| TumError::Io {
        path: p.clone(),
        source,
    };
    let mut f = std::fs::File::create(path).map_err(io)?;
    f.write_all(format_tum(poses).as_bytes()).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let a = Se3::exp(&omnislam_core::math::Vector6::new(
            1.0, -2.0, 3.0, 0.3, -0.2, 0.9,
        ));
        let poses = vec![
            TumPose {
                t: 0.0,
                T_world_rig: Se3::identity(),
            },
            TumPose {
                t: 0.1,
                T_world_rig: a,
            },
        ];
        let back = parse_tum(&format_tum(&poses), "x").unwrap();
        assert_eq!(back.len(), 2);
        let p = Vector3::new(0.4, 5.0, -1.0);
        let d = back[1].T_world_rig.transform_point(&p) - a.transform_point(&p);
        assert!(d.norm() < 1e-7);
        assert!(parse_tum("# c\n\n0 1 2 3 0 0 0 1\n", "x").unwrap().len() == 1);
        assert!(parse_tum("0 1 2 3 0 0 0\n", "x").is_err());
        assert!(parse_tum("0 1 2 3 0 0 0 0\n", "x").is_err());
        assert!(parse_tum("0 1 2 a 0 0 0 1\n", "x").is_err());
    }

    #[test]
    fn half_turns_read_as_half_turns() {
        // Heading −z in the simulator's y-down world is `0 1 0 0`; it was read
        // as a rotation of 0.00027 rad.
        for q in ["0 1 0 0", "1 0 0 0", "0 0 1 0"] {
            let p = parse_tum(&format!("0 0 0 0 {q}\n"), "x").unwrap();
            let angle = p[0].T_world_rig.rotation.angle();
            assert!(
                (angle - core::f64::consts::PI).abs() < 1e-12,
                "{q}: {angle}"
            );
        }
    }

    #[test]
    fn every_field_must_be_finite() {
        let good = ["1", "0", "0", "0", "0", "0", "0", "1"];
        for (k, name) in FIELDS.iter().enumerate() {
            for bad in ["nan", "NaN", "inf", "-infinity", "1e400"] {
                let mut f = good;
                f[k] = bad;
                let text = format!("# header\n0 0 0 0 0 0 0 1\n{}\n", f.join(" "));
                let e = parse_tum(&text, "traj.tum").unwrap_err().to_string();
                assert!(
                    e.starts_with("traj.tum:3: ") && e.contains(&format!("field {name} ")),
                    "{name} = {bad}: {e}"
                );
            }
        }
        let e = parse_tum("0 1 2 a 0 0 0 1\n", "x").unwrap_err().to_string();
        assert!(e.contains("field z `a`"), "{e}");
    }
}
