//! Which frames of a dataset a job runs on: a range of frame numbers as in
//! the file names, both ends inclusive.

/// A range of frame numbers (as in the file names, both ends inclusive),
/// with the text it was given as, for messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameSelection {
    /// The selection as written (`2..5`), quoted by errors.
    spec: String,
    /// First frame number selected.
    first: u64,
    /// Last frame number selected.
    last: u64,
}

impl FrameSelection {
    /// Parses a `--frames` selection. Forms: `A..B`, `A..=B`, `A..`, `..B`,
    /// `A`.
    pub fn parse(spec: &str) -> anyhow::Result<Self> {
        let spec = spec.trim();
        let parse = |s: &str, what: &str| -> anyhow::Result<Option<u64>> {
            let s = s.trim();
            if s.is_empty() {
                return Ok(None);
            }
            s.parse::<u64>().map(Some).map_err(|_| {
                anyhow::anyhow!("--frames `{spec}`: {what} `{s}` is not a frame number")
            })
        };
        let (lo, hi) = match spec.split_once("..") {
            Some((a, b)) => (
                parse(a, "start")?,
                parse(b.strip_prefix('=').unwrap_or(b), "end")?,
            ),
            None => {
                let n = parse(spec, "frame")?;
                if n.is_none() {
                    anyhow::bail!("--frames is empty");
                }
                (n, n)
            }
        };
        let (first, last) = (lo.unwrap_or(0), hi.unwrap_or(u64::MAX));
        if first > last {
            anyhow::bail!("--frames `{spec}`: start is after end");
        }
        Ok(Self {
            spec: spec.to_string(),
            first,
            last,
        })
    }

    /// The positions (indices into `numbers`, a dataset's frame numbers)
    /// the selection holds; an error when it holds none.
    pub fn positions(&self, numbers: &[u64]) -> anyhow::Result<Vec<usize>> {
        let sel: Vec<usize> = numbers
            .iter()
            .enumerate()
            .filter(|(_, &n)| (self.first..=self.last).contains(&n))
            .map(|(i, _)| i)
            .collect();
        if sel.is_empty() {
            anyhow::bail!(
                "--frames `{}` selects none of the dataset's frames ({})",
                self.spec,
                match (numbers.first(), numbers.last()) {
                    (Some(a), Some(b)) => format!("{a}..{b}"),
                    _ => "it has none".into(),
                }
            );
        }
        Ok(sel)
    }
}

/// The positions of `numbers` that `selection` holds; all of them without
/// a selection.
pub fn select_frames(
    selection: Option<&FrameSelection>,
    numbers: &[u64],
) -> anyhow::Result<Vec<usize>> {
    match selection {
        Some(s) => s.positions(numbers),
        None => Ok((0..numbers.len()).collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn select(spec: &str, numbers: &[u64]) -> anyhow::Result<Vec<usize>> {
        FrameSelection::parse(spec)?.positions(numbers)
    }

    #[test]
    fn frame_selection() {
        let nums = [1, 2, 3, 4, 5];
        assert_eq!(select_frames(None, &nums).unwrap(), vec![0, 1, 2, 3, 4]);
        assert_eq!(select("2..3", &nums).unwrap(), vec![1, 2]);
        assert_eq!(select("2..=3", &nums).unwrap(), vec![1, 2]);
        assert_eq!(select("4..", &nums).unwrap(), vec![3, 4]);
        assert_eq!(select("..1", &nums).unwrap(), vec![0]);
        assert_eq!(select("5", &nums).unwrap(), vec![4]);
        assert!(select("7..9", &nums).is_err());
        assert!(select("3..2", &nums).is_err());
        assert!(select("a..2", &nums).is_err());
        assert!(select("", &nums).is_err());
    }
}
