//! Per-frame AU records and OpenFace-style CSV files.
//!
//! Written columns: `input, frame, face_id, timestamp, confidence, success`, `pose_Tx, pose_Ty,
//! pose_Tz` (mm) and `pose_Rx, pose_Ry, pose_Rz` (radians, see [`crate::pose`]), then `AU01_r`
//! .. `AU45_r`, `AU01_c` .. `AU45_c`, then the 52 blendshape scores by their ARKit names. Values
//! that are not known (the pose and blendshapes of a row without a face) are left empty.
//!
//! Reading finds columns by name (surrounding spaces are ignored, as OpenFace writes `", "`), so
//! it takes OpenFace 2.x files, the 1.x layout without `face_id` (taken as 0) and `input`, and
//! the files written here. A row needs `frame` and the 17 intensity columns; presence columns
//! are read when there, otherwise derived from the intensities. A column that the reader looks
//! for and finds twice in the header is an error ([`CsvError::DuplicateColumn`]).

use std::path::{Path, PathBuf};

use crate::aus::{AU_NAMES, presence};
use crate::landmarker::BLENDSHAPE_NAMES;

/// One face in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct AuFrame {
    /// The input file the frame came from (empty when the file does not say).
    pub input: String,
    /// Frame number, from 1 (a photo is frame 1, as OpenFace numbers it).
    pub frame: u64,
    /// The face: its place in a photo; in a video its track, the same for one person from
    /// frame to frame ([`crate::landmarker::FaceTracker`]). 0 in a row without a face.
    pub face_id: u32,
    /// Time of the frame, s.
    pub timestamp: f64,
    /// Confidence that this is a face, in [0, 1]: `myoface detect` writes the landmark
    /// network's presence score (0 in a row without a face).
    pub confidence: f32,
    /// Whether a face was found (a row with `success` 0 has zero AUs).
    pub success: bool,
    /// AU intensities 0-5, in [`AU_NAMES`] order.
    pub intensity: [f32; 17],
    /// AU presence flags.
    pub present: [u8; 17],
    /// The 52 blendshapes, when known.
    pub blendshapes: Option<[f32; 52]>,
    /// Head translation (mm) and rotation (radians) as OpenFace reports them, when known.
    pub pose: Option<([f32; 3], [f32; 3])>,
}

impl AuFrame {
    /// A row for a frame without a face.
    pub fn no_face(input: &str, frame: u64, timestamp: f64) -> Self {
        Self {
            input: input.to_owned(),
            frame,
            face_id: 0,
            timestamp,
            confidence: 0.0,
            success: false,
            intensity: [0.0; 17],
            present: [0; 17],
            blendshapes: None,
            pose: None,
        }
    }
}

/// OpenFace's head-pose columns.
pub const POSE_COLUMNS: [&str; 6] = [
    "pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz",
];

/// A problem with an AU file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CsvError {
    /// The file could not be read or written.
    #[error("{path}: {detail}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// A needed column is missing.
    #[error("{path}: no column `{column}` (is this {layout}?)")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
        /// The layout the reader expected: "an OpenFace CSV" or "a Live Link Face CSV".
        layout: &'static str,
    },
    /// A column the reader needs appears twice in the header, so which one holds the values
    /// is not known.
    #[error("{path}: the header has column `{column}` twice (columns {first} and {second})")]
    DuplicateColumn {
        /// The file.
        path: PathBuf,
        /// The column's name.
        column: String,
        /// The first occurrence, 1-based.
        first: usize,
        /// The second, 1-based.
        second: usize,
    },
    /// A Live Link Face timecode that is neither `HH:MM:SS:FF` nor `HH:MM:SS.sss`.
    #[error(
        "{path}: line {line}: the timecode `{value}` is neither HH:MM:SS:FF (frames at 60 per \
         second) nor HH:MM:SS.sss"
    )]
    BadTimecode {
        /// The file.
        path: PathBuf,
        /// Line number, 1-based.
        line: usize,
        /// The text.
        value: String,
    },
    /// A value is not a number.
    #[error("{path}: line {line}, column `{column}`: `{value}` is not a number")]
    BadValue {
        /// The file.
        path: PathBuf,
        /// Line number, 1-based.
        line: usize,
        /// The column.
        column: String,
        /// The text.
        value: String,
    },
}

/// The CSV text of `rows`.
pub fn to_csv(rows: &[AuFrame]) -> String {
    let mut head = vec![
        "input".to_owned(),
        "frame".into(),
        "face_id".into(),
        "timestamp".into(),
        "confidence".into(),
        "success".into(),
    ];
    head.extend(POSE_COLUMNS.iter().map(|c| (*c).to_owned()));
    head.extend(AU_NAMES.iter().map(|a| format!("{a}_r")));
    head.extend(AU_NAMES.iter().map(|a| format!("{a}_c")));
    head.extend(BLENDSHAPE_NAMES.iter().map(|b| (*b).to_owned()));
    let mut text = head.join(",") + "\n";
    for r in rows {
        let quoted = if r.input.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", r.input.replace('"', "\"\""))
        } else {
            r.input.clone()
        };
        let mut fields = vec![
            quoted,
            r.frame.to_string(),
            r.face_id.to_string(),
            format!("{:.3}", r.timestamp),
            format!("{:.4}", r.confidence),
            u8::from(r.success).to_string(),
        ];
        match &r.pose {
            Some((t, rot)) => fields.extend(
                t.iter()
                    .map(|v| format!("{v:.3}"))
                    .chain(rot.iter().map(|v| format!("{v:.5}"))),
            ),
            None => fields.extend(std::iter::repeat_n(String::new(), 6)),
        }
        fields.extend(r.intensity.iter().map(|v| format!("{v:.4}")));
        fields.extend(r.present.iter().map(|v| v.to_string()));
        match &r.blendshapes {
            Some(b) => fields.extend(b.iter().map(|v| format!("{v:.6}"))),
            None => fields.extend(std::iter::repeat_n(String::new(), 52)),
        }
        text += &fields.join(",");
        text.push('\n');
    }
    text
}

/// Writes `rows` to `path` through a temporary file.
pub fn write_csv(path: &Path, rows: &[AuFrame]) -> Result<(), CsvError> {
    let io = |e: std::io::Error| CsvError::Io {
        path: path.to_owned(),
        detail: e.to_string(),
    };
    myoface_files::write_replacing(path, to_csv(rows).as_bytes()).map_err(io)
}

/// The file's text, without the byte-order mark that spreadsheet programs put first (it
/// would be part of the first column's name).
fn read_text(path: &Path) -> Result<String, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|e| CsvError::Io {
        path: path.to_owned(),
        detail: e.to_string(),
    })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_owned(),
        None => text,
    })
}

/// Seconds of a Live Link Face timecode: `HH:MM:SS:FF` with frames at 60 per second (a
/// sub-frame part after a dot is dropped), or `HH:MM:SS.sss`. Every part must be a number of
/// at least 0, minutes and seconds below 60 and frames below 60.
fn timecode_seconds(t: &str) -> Option<f64> {
    let parts: Vec<&str> = t.trim().split(':').collect();
    // Digits (and a dot in the seconds) only: Rust's parsers also take signs and exponents.
    let digits = |p: &str, dot: bool| {
        !p.is_empty() && p.chars().all(|c| c.is_ascii_digit() || (dot && c == '.'))
    };
    let number = |p: &str| digits(p, true).then(|| p.parse::<f64>().ok())?;
    let whole = |p: &str| digits(p, false).then(|| p.parse::<u32>().ok().map(f64::from))?;
    let (hours, minutes) = (whole(parts.first()?)?, whole(parts.get(1)?)?);
    let (seconds, frames) = match parts[..] {
        [_, _, s] => (number(s)?, 0.0),
        [_, _, s, f] => (whole(s)?, whole(f.split('.').next()?)?),
        _ => return None,
    };
    (minutes < 60.0 && seconds < 60.0 && frames < 60.0)
        .then(|| hours * 3600.0 + minutes * 60.0 + seconds + frames / 60.0)
}

/// Splits one CSV line (double quotes allowed around fields).
fn split(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut field)),
            _ => field.push(c),
        }
    }
    out.push(field);
    out.into_iter().map(|f| f.trim().to_owned()).collect()
}

/// The records of a CSV text, each with the line it starts on (1-based): the text is split at
/// line ends outside double quotes, so a quoted field may hold a line break, as [`to_csv`]
/// writes a file name that has one. A `\r` before a line end is dropped.
fn records(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let (mut start, mut line, mut start_line, mut quoted) = (0, 1, 1, false);
    let mut push = |from: usize, to: usize, at: usize| {
        let r = &text[from..to];
        out.push((at, r.strip_suffix('\r').unwrap_or(r)));
    };
    for (i, c) in text.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '\n' => {
                line += 1;
                if !quoted {
                    push(start, i, start_line);
                    (start, start_line) = (i + 1, line);
                }
            }
            _ => {}
        }
    }
    if start < text.len() {
        push(start, text.len(), start_line);
    }
    out
}

/// Where the header has the column `name` (compared by `same`), if it does; an error when it
/// has it twice.
fn find_column(
    path: &Path,
    header: &[String],
    name: &str,
    same: impl Fn(&str, &str) -> bool,
) -> Result<Option<usize>, CsvError> {
    let mut at = header
        .iter()
        .enumerate()
        .filter(|(_, h)| same(h, name))
        .map(|(i, _)| i);
    match (at.next(), at.next()) {
        (Some(first), Some(second)) => Err(CsvError::DuplicateColumn {
            path: path.to_owned(),
            column: name.to_owned(),
            first: first + 1,
            second: second + 1,
        }),
        (first, _) => Ok(first),
    }
}

/// Reads an OpenFace-style CSV (see the module docs).
pub fn read_csv(path: &Path) -> Result<Vec<AuFrame>, CsvError> {
    let text = read_text(path)?;
    let mut lines = records(&text).into_iter();
    let header = split(lines.next().map_or("", |(_, r)| r));
    let col = |name: &str| find_column(path, &header, name, |a, b| a == b);
    let need = |name: &str| {
        col(name)?.ok_or_else(|| CsvError::MissingColumn {
            path: path.to_owned(),
            column: name.to_owned(),
            layout: "an OpenFace CSV",
        })
    };
    let frame_col = need("frame")?;
    let r_cols: Vec<usize> = AU_NAMES
        .iter()
        .map(|a| need(&format!("{a}_r")))
        .collect::<Result<_, _>>()?;
    let c_cols: Vec<Option<usize>> = AU_NAMES
        .iter()
        .map(|a| col(&format!("{a}_c")))
        .collect::<Result<_, _>>()?;
    let b_cols: Vec<Option<usize>> = BLENDSHAPE_NAMES
        .iter()
        .map(|b| col(b))
        .collect::<Result<_, _>>()?;
    let p_cols: Vec<Option<usize>> = POSE_COLUMNS
        .iter()
        .map(|c| col(c))
        .collect::<Result<_, _>>()?;
    let (input_col, face_col, time_col, conf_col, ok_col) = (
        col("input")?,
        col("face_id")?,
        col("timestamp")?,
        col("confidence")?,
        col("success")?,
    );
    let mut rows = Vec::new();
    for (lineno, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f = split(line);
        let num = |c: usize| -> Result<f64, CsvError> {
            let v = f.get(c).map(String::as_str).unwrap_or("");
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| CsvError::BadValue {
                    path: path.to_owned(),
                    line: lineno,
                    column: header[c].clone(),
                    value: v.to_owned(),
                })
        };
        let opt = |c: Option<usize>, default: f64| c.map_or(Ok(default), num);
        let intensity: [f32; 17] =
            std::array::from_fn(|k| num(r_cols[k]).map(|v| v as f32).unwrap_or(f32::NAN));
        if let Some(k) = intensity.iter().position(|v| v.is_nan()) {
            num(r_cols[k])?;
        }
        let present = match c_cols.iter().all(Option::is_some) {
            true => {
                let mut p = [0u8; 17];
                for (k, c) in c_cols.iter().enumerate() {
                    p[k] = u8::from(num(c.expect("checked"))? >= 0.5);
                }
                p
            }
            false => presence(&intensity),
        };
        let blendshapes = if b_cols.iter().all(Option::is_some)
            && f.get(b_cols[0].expect("checked"))
                .is_some_and(|v| !v.is_empty())
        {
            let mut b = [0f32; 52];
            for (k, c) in b_cols.iter().enumerate() {
                b[k] = num(c.expect("checked"))? as f32;
            }
            Some(b)
        } else {
            None
        };
        let pose = if p_cols.iter().all(Option::is_some)
            && f.get(p_cols[0].expect("checked"))
                .is_some_and(|v| !v.is_empty())
        {
            let mut v = [0f32; 6];
            for (k, c) in p_cols.iter().enumerate() {
                v[k] = num(c.expect("checked"))? as f32;
            }
            Some(([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
        } else {
            None
        };
        rows.push(AuFrame {
            input: input_col
                .and_then(|c| f.get(c))
                .cloned()
                .unwrap_or_default(),
            frame: num(frame_col)? as u64,
            face_id: opt(face_col, 0.0)? as u32,
            timestamp: opt(time_col, 0.0)?,
            confidence: opt(conf_col, 1.0)? as f32,
            success: opt(ok_col, 1.0)? >= 0.5,
            intensity,
            present,
            blendshapes,
            pose,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_rows_read_back_the_same() {
        let mut a = AuFrame::no_face("photos/a, \"b\".jpg", 3, 0.1);
        a.success = true;
        a.face_id = 1;
        a.confidence = 0.9375;
        a.intensity[4] = 2.5;
        a.intensity[8] = 4.25;
        a.present = presence(&a.intensity);
        a.blendshapes = Some(std::array::from_fn(|i| i as f32 / 64.0));
        a.pose = Some(([12.5, -3.25, 480.0], [0.125, -0.25, 0.0625]));
        // A name with line breaks, quoted by the writer, reads back whole (it broke the
        // line-by-line reader).
        let b = AuFrame::no_face("two\nlines\r\n.png", 0, 0.0);
        let dir = std::env::temp_dir().join(format!("myoface-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("aus.csv");
        // A file of the user's named like a temporary stays as it was.
        let theirs = dir.join("aus.csv.partial");
        std::fs::write(&theirs, "the user's notes").unwrap();
        write_csv(&path, &[a.clone(), b.clone()]).unwrap();
        let back = read_csv(&path).unwrap();
        assert_eq!(back, vec![a, b]);
        assert_eq!(
            std::fs::read_to_string(&theirs).unwrap(),
            "the user's notes"
        );
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            2,
            "a temporary file was left"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn records_split_at_line_ends_outside_quotes() {
        let text = "a,b\r\n\"x\ny\",2\n\n3,\"\"\"\"\nlast";
        assert_eq!(
            records(text),
            [
                (1, "a,b"),
                (2, "\"x\ny\",2"),
                (4, ""),
                (5, "3,\"\"\"\""),
                (6, "last")
            ]
        );
    }

    #[test]
    fn missing_columns_and_bad_values_are_named() {
        let dir = std::env::temp_dir().join(format!("myoface-csv-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.csv");
        std::fs::write(&path, "frame, AU01_r\n1, 0.5\n").unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("no column `AU02_r`"), "{e}");
        let text = to_csv(&[AuFrame::no_face("a", 0, 0.0)]);
        let (head, row) = text.split_once('\n').unwrap();
        let mut fields: Vec<&str> = row.trim_end().split(',').collect();
        fields[12] = "abc"; // AU01_r
        std::fs::write(&path, format!("{head}\n{}\n", fields.join(","))).unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("line 2, column `AU01_r`: `abc`"), "{e}");
        // A column named twice is an error, not the first one's values.
        std::fs::write(&path, format!("{}, AU01_r\n{row}, 0\n", head.trim_end())).unwrap();
        let e = read_csv(&path).unwrap_err().to_string();
        assert!(e.contains("column `AU01_r` twice (columns 13 and"), "{e}");
        // A spreadsheet's byte-order mark before the header is not part of `frame`.
        std::fs::write(&path, format!("\u{feff}{text}")).unwrap();
        assert_eq!(read_csv(&path).unwrap().len(), 1);
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// Reads an ARKit blendshape CSV in Live Link Face's layout: `Timecode`, `BlendShapeCount`,
/// then one column per blendshape (`EyeBlinkLeft`, `JawOpen`, ...; matched to the ARKit names
/// without regard to case) and head and eye angles, which are ignored. One face per row; frames
/// are numbered from 1; the timestamp is read from the `HH:MM:SS:FF` timecode at 60 frames per
/// second (Live Link Face's rate) or an `HH:MM:SS.sss` one, and a timecode that is neither is
/// an error; without a `Timecode` column it is the row's index / 60. Blank lines are skipped
/// and are not frames. Blendshape values are clamped to [0, 1], the range of ARKit's
/// coefficients (a value that is not a finite number is an error), and a column named twice
/// in the header is an error. A byte-order mark before the header is skipped.
/// AUs come from the blendshapes ([`crate::aus::from_blendshapes`]).
pub fn read_arkit_csv(path: &Path) -> Result<Vec<AuFrame>, CsvError> {
    let text = read_text(path)?;
    let mut lines = records(&text).into_iter();
    let header = split(lines.next().map_or("", |(_, r)| r));
    let col = |name: &str| find_column(path, &header, name, |a, b| a.eq_ignore_ascii_case(b));
    let cols: Vec<Option<usize>> = BLENDSHAPE_NAMES
        .iter()
        .map(|n| col(n))
        .collect::<Result<_, _>>()?;
    if let Some(k) = cols.iter().skip(1).position(Option::is_none) {
        return Err(CsvError::MissingColumn {
            path: path.to_owned(),
            column: BLENDSHAPE_NAMES[k + 1].to_owned(),
            layout: "a Live Link Face CSV",
        });
    }
    let time_col = col("Timecode")?;
    let input = path.display().to_string();
    let mut rows = Vec::new();
    for (line_number, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        // The row's index among the data rows: blank lines are not frames.
        let i = rows.len();
        let f = split(line);
        let mut b = [0f32; 52];
        for (k, c) in cols.iter().enumerate() {
            let Some(c) = *c else { continue };
            let v = f.get(c).map(String::as_str).unwrap_or("");
            b[k] = v
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| CsvError::BadValue {
                    path: path.to_owned(),
                    line: line_number,
                    column: header[c].clone(),
                    value: v.to_owned(),
                })?
                .clamp(0.0, 1.0);
        }
        let timestamp = match time_col {
            Some(c) => {
                let t = f.get(c).map(String::as_str).unwrap_or("");
                timecode_seconds(t).ok_or_else(|| CsvError::BadTimecode {
                    path: path.to_owned(),
                    line: line_number,
                    value: t.to_owned(),
                })?
            }
            None => i as f64 / 60.0,
        };
        let intensity = crate::aus::from_blendshapes(&b, None);
        rows.push(AuFrame {
            input: input.clone(),
            frame: i as u64 + 1,
            face_id: 0,
            timestamp,
            confidence: 1.0,
            success: true,
            intensity,
            present: presence(&intensity),
            blendshapes: Some(b),
            pose: None,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod arkit_tests {
    use super::*;

    #[test]
    fn live_link_face_rows_become_aus() {
        let names: Vec<String> = BLENDSHAPE_NAMES[1..]
            .iter()
            .map(|n| {
                let mut c = n.chars();
                c.next()
                    .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                    .unwrap_or_default()
            })
            .collect();
        let mut text = format!(
            "Timecode,BlendShapeCount,{},TongueOut,HeadYaw\n",
            names.join(",")
        );
        let mut values = vec!["0".to_owned(); names.len()];
        let smile = names.iter().position(|n| n == "MouthSmileLeft").unwrap();
        values[smile] = "0.8".into();
        values[smile + 1] = "0.8".into();
        text += &format!("10:20:30:15.123,61,{},0,0.1\n", values.join(","));
        let dir = std::env::temp_dir().join(format!("myoface-arkit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("take.csv");
        std::fs::write(&path, &text).unwrap();
        let rows = read_arkit_csv(&path).unwrap();
        assert_eq!(rows.len(), 1);
        assert!(
            (rows[0].intensity[8] - 4.0).abs() < 1e-5,
            "AU12 from mouthSmile"
        );
        assert!(
            (rows[0].timestamp - (10.0 * 3600.0 + 20.0 * 60.0 + 30.0 + 15.0 / 60.0)).abs() < 1e-9
        );
        // Excel's byte-order mark, and timecodes with seconds and milliseconds.
        let seconds = text.replace("10:20:30:15.123", "00:00:01.500");
        std::fs::write(&path, format!("\u{feff}{seconds}")).unwrap();
        let rows = read_arkit_csv(&path).unwrap();
        assert_eq!(rows[0].timestamp, 1.5);
        for bad in [
            "-01:00:00:00",
            "00:61:00:00",
            "1e308:00:00:00",
            "soon",
            "00:00:+5",
        ] {
            std::fs::write(&path, text.replace("10:20:30:15.123", bad)).unwrap();
            let e = read_arkit_csv(&path).unwrap_err().to_string();
            assert!(e.contains(&format!("line 2: the timecode `{bad}`")), "{e}");
        }
        // Blank lines are not frames; values off [0, 1] are clamped to it.
        let row = format!("00:00:01.500,61,{},0,0.1\n", values.join(","));
        let mut wild = values.clone();
        wild[smile] = "1e30".into();
        wild[smile + 1] = "-5".into();
        let wild = format!("00:00:01.600,61,{},0,0.1\n", wild.join(","));
        let (head, _) = seconds.split_once('\n').unwrap();
        std::fs::write(&path, format!("{head}\n\n{row}\n\n{wild}")).unwrap();
        let rows = read_arkit_csv(&path).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.frame).collect::<Vec<_>>(),
            [1, 2],
            "frames count rows, not lines"
        );
        let b = rows[1].blendshapes.unwrap();
        let smile_left = BLENDSHAPE_NAMES
            .iter()
            .position(|n| n.eq_ignore_ascii_case("MouthSmileLeft"))
            .unwrap();
        assert_eq!((b[smile_left], b[smile_left + 1]), (1.0, 0.0));
        // Bad values and timecodes name their line, blank lines counted.
        std::fs::write(&path, format!("{head}\n\n{}", row.replace("0.8", "x"))).unwrap();
        let e = read_arkit_csv(&path).unwrap_err().to_string();
        assert!(e.contains("line 3, column `MouthSmileLeft`: `x`"), "{e}");
        // A column twice: which one is meant is not known.
        let twice = text.replacen("TongueOut", "JawOpen", 1);
        std::fs::write(&path, twice).unwrap();
        let e = read_arkit_csv(&path).unwrap_err().to_string();
        assert!(e.contains("column `jawOpen` twice"), "{e}");
        std::fs::write(&path, "Timecode,EyeBlinkLeft\n1,2\n").unwrap();
        let e = read_arkit_csv(&path).unwrap_err().to_string();
        assert!(
            e.contains("no column") && e.contains("Live Link Face"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
