//! Tables of named `f64` columns as CSV: a case's CSV read back (by `rauv oracle`) and the
//! tables written from numbers alone (the oracle's schedule). A run's own samples are a
//! typed [`crate::Trace`].

use std::path::Path;

use rauv_geometry::read_text_file_up_to;

use crate::error::SimError;

/// Largest CSV file [`Log::read_csv`] reads (bytes): a case's CSV takes about 620 bytes a
/// sample, so 256 MiB is a 12-hour mission at 0.1 s, and a mistaken path (`/dev/zero`, a
/// disk image) stops there instead of filling memory.
pub const MAX_LOG_FILE_BYTES: u64 = 256 << 20;

/// A table of named `f64` columns, one row per sample.
///
/// # Memory
/// [`Log::with_capacity`] reserves every column; [`Log::push_row`] then does not allocate
/// while the row count stays within that capacity.
#[derive(Clone, Debug)]
pub struct Log {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl Log {
    /// An empty log with these column names, room for `rows` rows.
    pub fn with_capacity(names: Vec<String>, rows: usize) -> Self {
        let columns = names.iter().map(|_| Vec::with_capacity(rows)).collect();
        Self { names, columns }
    }

    /// Column names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// `true` when no row was pushed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends one row.
    ///
    /// # Panics
    /// If `row` does not have one value per column (a programming error of the caller).
    pub fn push_row(&mut self, row: &[f64]) {
        assert_eq!(row.len(), self.names.len(), "one value per log column");
        for (column, &v) in self.columns.iter_mut().zip(row) {
            column.push(v);
        }
    }

    /// The column with this name, if any.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.columns[k].as_slice())
    }

    /// The log as CSV text: a header of column names, then one line per row.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.len() * self.names.len() * 10);
        out.push_str(&self.names.join(","));
        out.push('\n');
        for r in 0..self.len() {
            for (k, column) in self.columns.iter().enumerate() {
                if k > 0 {
                    out.push(',');
                }
                // Nine significant digits: far below any physical resolution here.
                out.push_str(&csv_number(column[r], 9));
            }
            out.push('\n');
        }
        out
    }

    /// Reads a CSV file as [`Log::write_csv`] writes it: a header of distinct column names,
    /// then one line of numbers per row, each with one value per column; UTF-8, at most
    /// [`MAX_LOG_FILE_BYTES`].
    pub fn read_csv(path: &Path) -> Result<Self, SimError> {
        let text =
            read_text_file_up_to(path, MAX_LOG_FILE_BYTES).map_err(|message| SimError::Io {
                path: path.to_path_buf(),
                message,
            })?;
        let fail = |line: usize, message: String| SimError::Csv {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text.lines();
        let header = lines
            .next()
            .ok_or_else(|| fail(1, "the file is empty".into()))?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        for (k, name) in names.iter().enumerate() {
            if name.is_empty() || names[..k].contains(name) {
                return Err(fail(
                    1,
                    format!("column {} has an empty or repeated name `{name}`", k + 1),
                ));
            }
        }
        let mut log = Self::with_capacity(names, 0);
        let mut row = Vec::with_capacity(log.names.len());
        for (index, line) in lines.enumerate() {
            let number = index + 2;
            row.clear();
            for (k, field) in line.split(',').enumerate() {
                let name = log.names.get(k).ok_or_else(|| {
                    fail(
                        number,
                        format!("more than the header's {} values", log.names.len()),
                    )
                })?;
                let value = field.trim().parse::<f64>().map_err(|_| {
                    fail(
                        number,
                        format!("column `{name}`: `{field}` is not a number"),
                    )
                })?;
                row.push(value);
            }
            if row.len() != log.names.len() {
                return Err(fail(
                    number,
                    format!(
                        "{} values, the header has {} columns",
                        row.len(),
                        log.names.len()
                    ),
                ));
            }
            log.push_row(&row);
        }
        Ok(log)
    }

    /// Writes [`Log::to_csv`] to a file.
    pub fn write_csv(&self, path: &Path) -> Result<(), SimError> {
        std::fs::write(path, self.to_csv()).map_err(|e| SimError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// `v` rounded to `digits` significant digits, in the shortest form that reads back as the
/// rounded value: plain decimals for ordinary magnitudes, exponent form for the very small
/// and the very large (so no 300-digit fields); zero and non-finite values as Rust writes them.
pub(crate) fn csv_number(v: f64, digits: usize) -> String {
    if v == 0.0 || !v.is_finite() {
        return v.to_string();
    }
    // Rounding through the decimal text cannot overflow, unlike scaling by 10^k.
    let rounded: f64 = format!("{v:.*e}", digits - 1).parse().unwrap_or(v);
    if (1e-4..1e15).contains(&rounded.abs()) {
        format!("{rounded}")
    } else {
        format!("{rounded:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_a_header_and_one_line_per_row() {
        let mut log = Log::with_capacity(vec!["t_s".into(), "x_m".into()], 2);
        log.push_row(&[0.0, 1.0 / 3.0]);
        log.push_row(&[0.1, -2.5e-7]);
        let csv = log.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines, ["t_s,x_m", "0,0.333333333", "0.1,-2.5e-7"]);
        assert_eq!(log.column("x_m").map(|c| c.len()), Some(2));
        assert!(log.column("y_m").is_none());
    }

    #[test]
    fn csv_reads_back_and_names_the_bad_field() {
        let dir = std::env::temp_dir().join(format!("rauv-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.csv");
        let mut log = Log::with_capacity(vec!["t_s".into(), "x_m".into()], 2);
        log.push_row(&[0.0, 1.0 / 3.0]);
        log.push_row(&[0.1, -2.5e-7]);
        log.write_csv(&path).unwrap();
        let back = Log::read_csv(&path).unwrap();
        assert_eq!(back.names(), log.names());
        assert_eq!(back.column("x_m"), Some(&[0.333333333, -2.5e-7][..]));
        for (text, expected) in [
            (
                "t_s,x_m\n0,zz\n",
                "line 2: column `x_m`: `zz` is not a number",
            ),
            ("t_s,x_m\n0\n", "line 2: 1 values, the header has 2 columns"),
            (
                "t_s,x_m\n0,1,2\n",
                "line 2: more than the header's 2 values",
            ),
            (
                "t_s,t_s\n",
                "line 1: column 2 has an empty or repeated name `t_s`",
            ),
            ("", "line 1: the file is empty"),
        ] {
            std::fs::write(&path, text).unwrap();
            let message = Log::read_csv(&path).unwrap_err().to_string();
            assert!(message.ends_with(expected), "{message}");
            assert!(message.contains("a.csv"), "{message}");
        }
        // Bytes that are not text (a binary file given by mistake).
        std::fs::write(&path, [0xff, 0xfe, 0x00, 0x81]).unwrap();
        let message = Log::read_csv(&path).unwrap_err().to_string();
        assert!(message.ends_with("a.csv: not UTF-8 text"), "{message}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rounding_keeps_significant_digits() {
        assert_eq!(csv_number(1234.56789, 6), "1234.57");
        assert_eq!(csv_number(-0.000123456, 3), "-0.000123");
        assert_eq!(csv_number(0.0, 9), "0");
        // Regressions: a subnormal became NaN (10^k overflowed), and tiny or huge values
        // were written with every decimal digit.
        assert_eq!(csv_number(1e-310, 9), "1e-310");
        assert_eq!(csv_number(-1.643_113_951_2e-21, 9), "-1.64311395e-21");
        assert_eq!(csv_number(1.5e300, 9), "1.5e300");
        assert_eq!(csv_number(f64::NAN, 9), "NaN");
    }
}
