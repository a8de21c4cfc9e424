//! Training pairs: AU intensities and the activations that produced them.
//!
//! The CSV layout: one header row, then one row per pair. The 17 AU columns are found by name
//! (`AU01` or OpenFace's `AU01_r`, case-insensitive, surrounding spaces ignored) and the output
//! columns by the names the caller asks for; other columns (a frame number, the expression's
//! name) are ignored, whatever text they hold. The file is UTF-8 (a byte-order mark is
//! skipped); blank lines, and lines of spaces, are skipped. Every AU intensity must be a number in [0, 5] (the FACS scale that OpenFace's
//! `_r` columns use) and every activation one in [0, 1]: a value outside is a mistake in the
//! file (a column of another scale, a sign), which training would silently learn.

use std::path::{Path, PathBuf};

use crate::{AU_COUNT, AU_NAMES, OUTPUT_COUNT};

/// The range of an AU intensity in a training file: the FACS scale.
const AU_RANGE: (f32, f32, &str) = (0.0, 5.0, "[0, 5]");
/// The range of an activation in a training file.
const ACTIVATION_RANGE: (f32, f32, &str) = (0.0, 1.0, "[0, 1]");

/// A problem with training data.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The CSV is malformed (e.g. rows of different lengths).
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// What the CSV reader reported.
        source: csv::Error,
    },
    /// A column is missing from the header.
    #[error(
        "{path}: no column `{column}` in the header (AU columns are AU01..AU45 or AU01_r..; outputs are named as the face's activations)"
    )]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
    },
    /// Two columns of the header give the same value (`AU01` and `AU01_r`, or one name twice):
    /// which one to train on would be a guess.
    #[error("{path}: the columns `{first}` and `{second}` both give `{column}`; keep one")]
    AmbiguousColumn {
        /// The file.
        path: PathBuf,
        /// What they give.
        column: String,
        /// The first column's header.
        first: String,
        /// The second's.
        second: String,
    },
    /// A value is not a finite number in its column's range.
    #[error("{path}: line {line}, column `{column}`: `{value}` is not a finite number in {range}")]
    BadValue {
        /// The file.
        path: PathBuf,
        /// Line number, 1-based, the header being line 1.
        line: u64,
        /// The column.
        column: String,
        /// The text found.
        value: String,
        /// The range of the column, e.g. `[0, 5]`.
        range: &'static str,
    },
    /// The file has a header but no pairs.
    #[error("{path}: no data rows")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file is empty (or blank): no header, no pairs.
    #[error("{path}: the file is empty; expected a header row, then one row per pair")]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },
    /// Text that is not UTF-8 where it is read (another column may hold any bytes).
    #[error("{path}: {detail}; save it as UTF-8")]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// Where.
        detail: String,
    },
    /// A row has more or fewer fields than the header.
    #[error("{path}: line {line} has {found} fields, the header {expected}")]
    RowLength {
        /// The file.
        path: PathBuf,
        /// Line number, 1-based, the header being line 1.
        line: u64,
        /// Fields in the row.
        found: u64,
        /// Fields in the header.
        expected: u64,
    },
    /// Buffers given in memory do not fit.
    #[error("invalid dataset: {0}")]
    Invalid(String),
}

/// Pairs of (17 AU intensities, 56 target values), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// `len() * 17` AU intensities.
    pub aus: Vec<f32>,
    /// `len() * 56` targets.
    pub targets: Vec<f32>,
    /// The names of the 56 targets.
    pub output_names: Vec<String>,
}

impl Dataset {
    /// A dataset from buffers; checks lengths and that every value is finite.
    pub fn new(
        aus: Vec<f32>,
        targets: Vec<f32>,
        output_names: Vec<String>,
    ) -> Result<Self, DataError> {
        if output_names.len() != OUTPUT_COUNT {
            return Err(DataError::Invalid(format!(
                "{} output names, expected {OUTPUT_COUNT}",
                output_names.len()
            )));
        }
        if !aus.len().is_multiple_of(AU_COUNT)
            || !targets.len().is_multiple_of(OUTPUT_COUNT)
            || aus.len() / AU_COUNT != targets.len() / OUTPUT_COUNT
            || aus.is_empty()
        {
            return Err(DataError::Invalid(format!(
                "{} AU values and {} targets do not make whole pairs of 17 and 56",
                aus.len(),
                targets.len()
            )));
        }
        if let Some(i) = aus.iter().chain(&targets).position(|v| !v.is_finite()) {
            return Err(DataError::Invalid(format!("value {i} is not finite")));
        }
        Ok(Self {
            aus,
            targets,
            output_names,
        })
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.aus.len() / AU_COUNT
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.aus.is_empty()
    }

    /// Reads pairs from a CSV file, taking the outputs from the columns `output_names`.
    pub fn read_csv(path: &Path, output_names: &[String]) -> Result<Self, DataError> {
        let file = std::fs::read(path).map_err(|source| DataError::Io {
            path: path.to_owned(),
            source,
        })?;
        if file.starts_with(&[0xff, 0xfe]) || file.starts_with(&[0xfe, 0xff]) {
            return Err(DataError::NotUtf8 {
                path: path.to_owned(),
                detail: "the file is UTF-16 text".into(),
            });
        }
        // A spreadsheet's byte-order mark is not part of the first column's name.
        let bytes = file.strip_prefix(b"\xef\xbb\xbf").unwrap_or(&file);
        if bytes.iter().all(u8::is_ascii_whitespace) {
            return Err(DataError::EmptyFile {
                path: path.to_owned(),
            });
        }
        // Line numbers from the records' byte offsets: the csv crate's own line count is off
        // by one per CRLF line end and per blank line before the record.
        // A line ends at LF, CRLF or a lone CR (old Mac files, which the csv crate reads too).
        let line_ends: Vec<usize> = (0..bytes.len())
            .filter(|&i| bytes[i] == b'\n' || bytes[i] == b'\r' && bytes.get(i + 1) != Some(&b'\n'))
            .collect();
        let line_of = |byte: u64| {
            // The offset can point at the line end before the record (after a CR).
            let mut at = byte as usize;
            while bytes.get(at).is_some_and(|b| *b == b'\r' || *b == b'\n') {
                at += 1;
            }
            1 + line_ends.partition_point(|&e| e < at) as u64
        };
        let csv_err = |source| DataError::Csv {
            path: path.to_owned(),
            source,
        };
        // Rows as bytes, so that a column that is not read may hold any text (a note in
        // Latin-1); their lengths are checked here, where a blank line can be told apart.
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(bytes);
        let header: Vec<String> = reader
            .byte_headers()
            .map_err(csv_err)?
            .iter()
            .map(|h| String::from_utf8_lossy(h).into_owned())
            .collect();
        let find = |name: &str, alt: Option<String>| {
            let mut matching = header.iter().enumerate().filter(|(_, h)| {
                h.eq_ignore_ascii_case(name)
                    || alt.as_deref().is_some_and(|a| h.eq_ignore_ascii_case(a))
            });
            let (column, first) = matching.next().ok_or_else(|| DataError::MissingColumn {
                path: path.to_owned(),
                column: name.to_owned(),
            })?;
            match matching.next() {
                Some((_, second)) => Err(DataError::AmbiguousColumn {
                    path: path.to_owned(),
                    column: name.to_owned(),
                    first: first.to_owned(),
                    second: second.to_owned(),
                }),
                None => Ok(column),
            }
        };
        let au_cols: Vec<usize> = AU_NAMES
            .iter()
            .map(|au| find(au, Some(format!("{au}_r"))))
            .collect::<Result<_, _>>()?;
        let out_cols: Vec<usize> = output_names
            .iter()
            .map(|n| find(n, None))
            .collect::<Result<_, _>>()?;
        let (mut aus, mut targets) = (Vec::new(), Vec::new());
        for record in reader.byte_records() {
            let record = record.map_err(csv_err)?;
            let line = record.position().map_or(0, |p| line_of(p.byte()));
            // A line of spaces alone is blank, as an empty one is.
            if record.len() == 1 && record[0].is_empty() {
                continue;
            }
            if record.len() != header.len() {
                return Err(DataError::RowLength {
                    path: path.to_owned(),
                    line,
                    found: record.len() as u64,
                    expected: header.len() as u64,
                });
            }
            let columns = [
                (&au_cols, &mut aus, AU_RANGE),
                (&out_cols, &mut targets, ACTIVATION_RANGE),
            ];
            for (cols, dest, (lo, hi, range)) in columns {
                for &c in cols {
                    let text = std::str::from_utf8(record.get(c).unwrap_or(b"")).map_err(|_| {
                        DataError::NotUtf8 {
                            path: path.to_owned(),
                            detail: format!(
                                "line {line}, column `{}` is not UTF-8 text",
                                header[c]
                            ),
                        }
                    })?;
                    match text.parse::<f32>() {
                        Ok(v) if (lo..=hi).contains(&v) => dest.push(v),
                        _ => {
                            return Err(DataError::BadValue {
                                path: path.to_owned(),
                                line,
                                column: header[c].to_owned(),
                                value: text.to_owned(),
                                range,
                            });
                        }
                    }
                }
            }
        }
        if aus.is_empty() {
            return Err(DataError::Empty {
                path: path.to_owned(),
            });
        }
        Self::new(aus, targets, output_names.to_vec())
    }

    /// Writes the pairs as CSV (AU columns `AU01`.., then the outputs), through a temporary file.
    pub fn write_csv(&self, path: &Path) -> Result<(), DataError> {
        let csv_err = |source| DataError::Csv {
            path: path.to_owned(),
            source,
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(
            AU_NAMES
                .iter()
                .copied()
                .chain(self.output_names.iter().map(String::as_str)),
        )
        .map_err(csv_err)?;
        for (a, t) in self
            .aus
            .chunks_exact(AU_COUNT)
            .zip(self.targets.chunks_exact(OUTPUT_COUNT))
        {
            w.write_record(a.iter().chain(t).map(|v| v.to_string()))
                .map_err(csv_err)?;
        }
        let bytes = w.into_inner().map_err(|e| DataError::Io {
            path: path.to_owned(),
            source: e.into_error(),
        })?;
        myoface_files::write_replacing(path, &bytes).map_err(|source| DataError::Io {
            path: path.to_owned(),
            source,
        })
    }
}
