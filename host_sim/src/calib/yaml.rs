//! Navigating a parsed YAML document with errors that name file and field.

use super::error::{CalibError, FieldProblem};
use serde_norway::Value;
use std::path::{Path, PathBuf};

/// A parsed YAML file.
pub(crate) struct Document {
    value: Value,
    file: PathBuf,
}

impl Document {
    /// Parses `text`, read from `file`.
    pub(crate) fn parse(text: &str, file: &Path) -> Result<Self, CalibError> {
        let value: Value = serde_norway::from_str(text).map_err(|e| CalibError::Syntax {
            file: file.to_owned(),
            message: e.to_string(),
        })?;
        if !value.is_mapping() {
            return Err(CalibError::Syntax {
                file: file.to_owned(),
                message: "the top level is not a mapping".into(),
            });
        }
        Ok(Self {
            value,
            file: file.to_owned(),
        })
    }

    /// The top-level mapping.
    pub(crate) fn root(&self) -> Node<'_> {
        Node {
            value: Some(&self.value),
            path: String::new(),
            file: &self.file,
        }
    }

    /// The file it was read from.
    pub(crate) fn file(&self) -> &Path {
        &self.file
    }
}

/// A (possibly absent) value at a field path.
pub(crate) struct Node<'a> {
    value: Option<&'a Value>,
    path: String,
    file: &'a Path,
}

impl<'a> Node<'a> {
    fn error(&self, problem: FieldProblem) -> CalibError {
        CalibError::field(self.file, self.path.clone(), problem)
    }

    /// An error about this field.
    pub(crate) fn invalid(&self, problem: FieldProblem) -> CalibError {
        self.error(problem)
    }

    /// `true` when this is a mapping that has `key`.
    pub(crate) fn has(&self, key: &str) -> bool {
        self.value.and_then(|v| v.get(key)).is_some()
    }

    /// The child `key` (absent when this is not a mapping or lacks it).
    pub(crate) fn get(&self, key: &str) -> Node<'a> {
        let path = if self.path.is_empty() {
            key.to_owned()
        } else {
            format!("{}.{key}", self.path)
        };
        Node {
            value: self.value.and_then(|v| v.get(key)),
            path,
            file: self.file,
        }
    }

    /// The child `key` if present.
    pub(crate) fn optional(&self, key: &str) -> Option<Node<'a>> {
        let child = self.get(key);
        child.value.filter(|v| !v.is_null()).map(|_| child)
    }

    fn present(&self) -> Result<&'a Value, CalibError> {
        self.value
            .filter(|v| !v.is_null())
            .ok_or_else(|| self.error(FieldProblem::Missing))
    }

    /// The elements of a sequence.
    pub(crate) fn seq(&self) -> Result<Vec<Node<'a>>, CalibError> {
        let seq = self
            .present()?
            .as_sequence()
            .ok_or_else(|| self.error(FieldProblem::WrongType { expected: "a list" }))?;
        Ok(seq
            .iter()
            .enumerate()
            .map(|(i, v)| Node {
                value: Some(v),
                path: format!("{}[{i}]", self.path),
                file: self.file,
            })
            .collect())
    }

    /// A finite number.
    pub(crate) fn f64(&self) -> Result<f64, CalibError> {
        let v = self.present()?;
        let x = v.as_f64().ok_or_else(|| {
            self.error(FieldProblem::WrongType {
                expected: "a number",
            })
        })?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.error(FieldProblem::NonFinite))
        }
    }

    /// A non-negative integer.
    pub(crate) fn u64(&self) -> Result<u64, CalibError> {
        let v = self.present()?;
        v.as_u64().ok_or_else(|| {
            self.error(FieldProblem::WrongType {
                expected: "a non-negative integer",
            })
        })
    }

    /// A string.
    pub(crate) fn str(&self) -> Result<&'a str, CalibError> {
        let v = self.present()?;
        v.as_str().ok_or_else(|| {
            self.error(FieldProblem::WrongType {
                expected: "a string",
            })
        })
    }

    /// A list of finite numbers, of exactly `len` entries when given.
    pub(crate) fn f64_list(&self, len: Option<usize>) -> Result<Vec<f64>, CalibError> {
        let items = self.seq()?;
        if let Some(n) = len {
            if items.len() != n {
                return Err(self.error(FieldProblem::WrongLength {
                    expected: n.to_string(),
                    found: items.len(),
                }));
            }
        }
        let mut out = Vec::with_capacity(items.len());
        for item in &items {
            let v = item.value.and_then(Value::as_f64).ok_or_else(|| {
                self.error(FieldProblem::WrongType {
                    expected: "a list of numbers",
                })
            })?;
            if !v.is_finite() {
                return Err(self.error(FieldProblem::NonFinite));
            }
            out.push(v);
        }
        Ok(out)
    }

    /// A list of exactly `N` finite numbers.
    pub(crate) fn f64_array<const N: usize>(&self) -> Result<[f64; N], CalibError> {
        let v = self.f64_list(Some(N))?;
        let mut out = [0.0; N];
        out.copy_from_slice(&v);
        Ok(out)
    }
}
