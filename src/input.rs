//! Arrays as a user gives them (values in C order and a shape) and the checks shared by every
//! entry point of the core, so that each input is validated in one place, before any table is
//! touched.

use crate::error::{CoreError, Result};

/// A user's array: its values in C order and its shape (`[]` for a scalar).
#[derive(Debug, Clone, Copy)]
pub struct ArrayRef<'a> {
    pub data: &'a [f64],
    pub shape: &'a [usize],
}

/// How an array of coordinates reads against a space of `n` axes: one point or a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Shape `(n,)`, or a scalar when `n == 1`.
    One,
    /// Shape `(B, n)`.
    Batch(usize),
}

impl Layout {
    /// Rows the values hold: 1 for one point.
    pub fn rows(self) -> usize {
        match self {
            Layout::One => 1,
            Layout::Batch(b) => b,
        }
    }
}

impl<'a> ArrayRef<'a> {
    pub fn new(data: &'a [f64], shape: &'a [usize]) -> Self {
        ArrayRef { data, shape }
    }

    /// A 1-D array (or a scalar, read as one value).
    pub fn vector(&self, arg: &str) -> Result<&'a [f64]> {
        if self.shape.len() > 1 {
            return Err(CoreError::new(
                arg,
                format!("expected a 1-D array, got shape {}", shape_str(self.shape)),
            ));
        }
        Ok(self.data)
    }

    /// One point of `n` finite coordinates, shape `(n,)` (a scalar if `n == 1`), or a batch
    /// of them, shape `(B, n)`.
    pub fn points(&self, arg: &str, n: usize) -> Result<Layout> {
        let layout = match self.shape {
            [] if n == 1 => Layout::One,
            [k] if *k == n => Layout::One,
            [b, k] if *k == n => Layout::Batch(*b),
            s => {
                return Err(CoreError::new(
                    arg,
                    format!(
                        "expected shape ({},) for one point or (B, {}) for a batch, got {}",
                        n,
                        n,
                        shape_str(s)
                    ),
                ))
            }
        };
        check_finite(arg, self.data)?;
        Ok(layout)
    }

    /// Exactly one point of `n` finite coordinates.
    pub fn point(&self, arg: &str, n: usize, hint: &str) -> Result<&'a [f64]> {
        match self.points(arg, n)? {
            Layout::One => Ok(self.data),
            Layout::Batch(_) => Err(CoreError::new(arg, hint.to_string())),
        }
    }

    /// A batch of rows of `n` values, shape `(B, n)` (for `n == 1` also `(B,)`): B. Only the
    /// shape is checked: the batch's users check the values once, with everything else.
    pub fn rows(&self, arg: &str, n: usize) -> Result<usize> {
        self.row_count(n)
            .ok_or_else(|| shape_error(arg, &format!("shape (B, {})", n), self.shape))
    }

    /// Terminal flags of a batch of `b` transitions, shape `(b,)`: each 0 or 1 (a bool array
    /// arrives as 0.0 / 1.0).
    pub fn flags(&self, arg: &str, b: usize) -> Result<Vec<bool>> {
        if self.shape != [b] {
            return Err(CoreError::new(
                arg,
                format!("expected shape ({},), got {}", b, shape_str(self.shape)),
            ));
        }
        if let Some(v) = self.data.iter().find(|&&v| v != 0.0 && v != 1.0) {
            return Err(CoreError::new(
                arg,
                format!("expected booleans (or 0 and 1), got {}", v),
            ));
        }
        Ok(self.data.iter().map(|&v| v != 0.0).collect())
    }
}

/// Formats a shape as numpy prints it: `(3,)`, `(2, 5)`.
pub fn shape_str(s: &[usize]) -> String {
    match s {
        [k] => format!("({},)", k),
        _ => format!(
            "({})",
            s.iter()
                .map(|k| k.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Rejects NaN and infinities, which would silently poison the table.
pub fn check_finite(arg: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(CoreError::new(
            arg,
            format!("must be finite, got {} at position {}", values[i], i),
        )),
    }
}

/// Checks that a flat row-major buffer holds whole rows of `width` values: the row count.
pub fn check_rows(arg: &str, values: &[f64], width: usize) -> Result<usize> {
    if width == 0 || !values.len().is_multiple_of(width) {
        return Err(CoreError::new(
            arg,
            format!(
                "expected rows of length {}, got {} values",
                width,
                values.len()
            ),
        ));
    }
    Ok(values.len() / width)
}

/// A count (frames, sweeps, points) that must be a whole number >= 0.
pub fn check_count(arg: &str, v: i64) -> Result<usize> {
    usize::try_from(v)
        .map_err(|_| CoreError::new(arg, format!("must be a whole number >= 0, got {}", v)))
}

/// A number `v` that must be finite and strictly between `lo` and `hi`; `what` says so.
pub fn check_between(arg: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<()> {
    if v.is_finite() && v > lo && v < hi {
        Ok(())
    } else {
        Err(CoreError::new(arg, format!("{}, got {}", what, v)))
    }
}

/// One finite number.
pub fn check_finite_number(arg: &str, v: f64) -> Result<()> {
    check_between(arg, v, f64::NEG_INFINITY, f64::INFINITY, "must be finite")
}

/// An image side of 1 to `max` pixels.
pub fn check_side(arg: &str, v: i64, max: i64) -> Result<usize> {
    if (1..=max).contains(&v) {
        Ok(v as usize)
    } else {
        Err(CoreError::new(
            arg,
            format!("must be between 1 and {} pixels, got {}", max, v),
        ))
    }
}

/// `margin`, pixels added around a ball's image: in [0, 1e6).
pub fn check_margin(margin: f64) -> Result<()> {
    if !(0.0..1e6).contains(&margin) {
        return Err(CoreError::new(
            "margin",
            format!("must be a number of pixels in [0, 1e6), got {}", margin),
        ));
    }
    Ok(())
}

/// The error for an array of the wrong shape, worded as every entry point words it:
/// `expected {what was wanted}, got {the shape}`.
pub fn shape_error(arg: &str, expected: &str, shape: &[usize]) -> CoreError {
    CoreError::new(
        arg,
        format!("expected {}, got {}", expected, shape_str(shape)),
    )
}

/// Refuses a data set without a row: `rows` if there is one.
pub fn check_nonempty(arg: &str, rows: usize) -> Result<usize> {
    if rows == 0 {
        return Err(CoreError::new(arg, "the data set is empty"));
    }
    Ok(rows)
}

/// Shapes of tables, data sets and trajectories, read the same way by every entry point.
impl<'a> ArrayRef<'a> {
    /// B, if the shape is `(B, n)` (for `n == 1` also `(B,)`).
    pub fn row_count(&self, n: usize) -> Option<usize> {
        match self.shape {
            [b, k] if *k == n => Some(*b),
            [b] if n == 1 => Some(*b),
            _ => None,
        }
    }

    /// Rows of `n` finite values, shape `(B, n)` (for `n == 1` also `(B,)`): B.
    pub fn finite_rows(&self, arg: &str, n: usize) -> Result<usize> {
        let b = self.rows(arg, n)?;
        check_finite(arg, self.data)?;
        Ok(b)
    }

    /// `(rows, columns)` of a 2-D array, if it has `rows` rows and `cols` columns; `None`
    /// takes any number of rows, or any number of columns above zero.
    pub fn matrix(&self, rows: Option<usize>, cols: Option<usize>) -> Option<(usize, usize)> {
        match self.shape {
            [r, c] if rows.is_none_or(|w| w == *r) && cols.map_or(*c >= 1, |w| w == *c) => {
                Some((*r, *c))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts() {
        let d = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(
            ArrayRef::new(&d, &[2, 2]).points("x", 2),
            Ok(Layout::Batch(2))
        );
        assert_eq!(ArrayRef::new(&d[..2], &[2]).points("x", 2), Ok(Layout::One));
        assert_eq!(ArrayRef::new(&d[..1], &[]).points("x", 1), Ok(Layout::One));
        let e = ArrayRef::new(&d[..3], &[3]).points("x", 2).unwrap_err();
        assert_eq!(e.arg, "x");
        assert!(e.msg.contains("got (3,)"), "{}", e.msg);
        assert_eq!(ArrayRef::new(&d, &[4]).rows("r", 1), Ok(4));
        assert!(ArrayRef::new(&d, &[2, 2]).rows("r", 1).is_err());
        assert!(ArrayRef::new(&[1.0, f64::NAN], &[2])
            .points("x", 2)
            .is_err());
        assert_eq!(
            ArrayRef::new(&[0.0, 1.0], &[2]).flags("t", 2),
            Ok(vec![false, true])
        );
        assert!(ArrayRef::new(&[0.5, 1.0], &[2]).flags("t", 2).is_err());
        assert!(ArrayRef::new(&d, &[2, 2]).vector("low").is_err());
        assert_eq!(check_count("epochs", -1).unwrap_err().arg, "epochs");
    }

    #[test]
    fn tables_rows_and_their_errors() {
        let d = [1.0, 2.0, 3.0, 4.0];
        let m = ArrayRef::new(&d, &[2, 2]);
        assert_eq!(m.matrix(None, None), Some((2, 2)));
        assert_eq!(m.matrix(Some(2), Some(2)), Some((2, 2)));
        assert_eq!(m.matrix(Some(3), None), None);
        assert_eq!(ArrayRef::new(&[], &[2, 0]).matrix(None, None), None);
        assert_eq!(
            ArrayRef::new(&[], &[2, 0]).matrix(None, Some(0)),
            Some((2, 0))
        );
        assert_eq!(ArrayRef::new(&d, &[4]).matrix(None, None), None);
        assert_eq!(
            ArrayRef::new(&[1.0, f64::INFINITY], &[2])
                .finite_rows("t", 1)
                .unwrap_err()
                .arg,
            "t"
        );
        assert_eq!(
            shape_error("q", "shape (3, 2)", &[2]).to_string(),
            "q: expected shape (3, 2), got (2,)"
        );
        assert_eq!(check_nonempty("data", 0).unwrap_err().arg, "data");
    }
}
