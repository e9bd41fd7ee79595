//! Temporal consistency of loop candidates (ORB-SLAM's `DetectLoop`, with
//! groups of consecutive keyframe ids standing in for covisibility groups
//! as in DBoW2's islands): a candidate is accepted only when the queries
//! of several consecutive keyframes each found a candidate near it.

use super::keyframe_database::Candidate;
use heapless::Vec;

/// Settings of [`TemporalConsistency`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ConsistencyParams {
    /// A candidate's group spans the keyframe ids within `span` of it; a
    /// later query's candidate continues the group when its span overlaps.
    pub span: u32,
    /// Consecutive queries (this one included) whose candidates must fall
    /// in one group before it is accepted (ORB-SLAM: 3 after the first,
    /// i.e. 4).
    pub required: u32,
    /// Largest step between the ids of consecutive queries that still
    /// counts as consecutive (1 when every keyframe is queried).
    pub max_gap: u32,
}

impl Default for ConsistencyParams {
    /// Groups of ±3 keyframes, 3 consecutive queries, every keyframe
    /// queried.
    fn default() -> Self {
        Self {
            span: 3,
            required: 3,
            max_gap: 1,
        }
    }
}

/// A group of candidate keyframe ids `[first, last]` found by `count`
/// consecutive queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ConsistentGroup {
    /// First keyframe id of the group.
    pub first: u32,
    /// Last keyframe id of the group.
    pub last: u32,
    /// Consecutive queries that found it, this one included.
    pub count: u32,
}

impl ConsistentGroup {
    fn overlaps(&self, first: u32, last: u32) -> bool {
        first <= self.last && self.first <= last
    }
}

/// Why [`TemporalConsistency::update`] failed (its state is then as before
/// the call).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ConsistencyError {
    /// The candidates make more groups than the capacity `G`.
    GroupsFull {
        /// The capacity.
        capacity: usize,
    },
    /// More candidates are accepted than the output holds.
    AcceptedFull {
        /// The output's capacity.
        capacity: usize,
    },
}

/// The groups of the last query's candidates, up to `G` of them.
#[derive(Clone, Debug)]
pub struct TemporalConsistency<const G: usize> {
    params: ConsistencyParams,
    groups: Vec<ConsistentGroup, G>,
    last_query: Option<u32>,
}

impl<const G: usize> TemporalConsistency<G> {
    /// No groups yet.
    pub fn new(params: ConsistencyParams) -> Self {
        Self {
            params,
            groups: Vec::new(),
            last_query: None,
        }
    }

    /// The groups after the last update.
    pub fn groups(&self) -> &[ConsistentGroup] {
        &self.groups
    }

    /// Forgets every group (after a loop is closed, or tracking is lost).
    pub fn reset(&mut self) {
        self.groups.clear();
        self.last_query = None;
    }

    /// Takes the candidates of the query of keyframe `query` (ids
    /// increasing from call to call): each candidate's span
    /// `[id − span, id + span]` joins the candidates of this query it
    /// overlaps into one group; a group continues every group of the
    /// previous query it overlaps (when the previous query was at most
    /// `max_gap` ids before), its count one more than the largest of
    /// theirs. The candidates whose group reaches `required` are appended
    /// to `accepted` (cleared first), in the order given.
    pub fn update<const A: usize>(
        &mut self,
        query: u32,
        candidates: &[Candidate],
        accepted: &mut Vec<Candidate, A>,
    ) -> Result<(), ConsistencyError> {
        accepted.clear();
        let consecutive = self
            .last_query
            .is_some_and(|q| query > q && query - q <= self.params.max_gap);
        let span = self.params.span;
        let mut groups: Vec<ConsistentGroup, G> = Vec::new();
        for c in candidates {
            let first = c.keyframe.saturating_sub(span);
            let last = c.keyframe.saturating_add(span);
            if let Some(g) = groups.iter_mut().find(|g| g.overlaps(first, last)) {
                g.first = g.first.min(first);
                g.last = g.last.max(last);
            } else {
                groups
                    .push(ConsistentGroup {
                        first,
                        last,
                        count: 1,
                    })
                    .map_err(|_| ConsistencyError::GroupsFull { capacity: G })?;
            }
        }
        if consecutive {
            for g in groups.iter_mut() {
                let before = self
                    .groups
                    .iter()
                    .filter(|p| p.overlaps(g.first, g.last))
                    .map(|p| p.count)
                    .max();
                if let Some(n) = before {
                    g.count = n.saturating_add(1);
                }
            }
        }
        for c in candidates {
            let in_accepted_group = groups.iter().any(|g| {
                g.count >= self.params.required && g.first <= c.keyframe && c.keyframe <= g.last
            });
            if in_accepted_group {
                accepted
                    .push(*c)
                    .map_err(|_| ConsistencyError::AcceptedFull { capacity: A })?;
            }
        }
        self.groups = groups;
        self.last_query = Some(query);
        Ok(())
    }
}
