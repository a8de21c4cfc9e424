//! Video frames through an `ffmpeg` subprocess (Debian's `ffmpeg`, which `scripts/setup.sh`
//! installs): `ffprobe` for the size, rotation, frame rate and the frames' presentation times,
//! then `ffmpeg` decoding to raw 8-bit RGB on its standard output, one frame at a time (a
//! variable-rate video's decoded frames each once, at their own times). Rotated phone videos
//! come out upright (ffmpeg's default autorotation), as OpenCV reads them.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, ChildStderr, ChildStdout, Command, Stdio};
use std::thread::JoinHandle;

use crate::frame::Frame;

/// A problem with a video.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VideoError {
    /// `ffmpeg` or `ffprobe` is not installed.
    #[error(
        "{path}: reading a video needs {tool}, which is not installed or not on PATH; install it \
         (Debian: apt-get install ffmpeg)"
    )]
    MissingTool {
        /// The video.
        path: String,
        /// The program.
        tool: &'static str,
    },
    /// The file is not a readable video.
    #[error("{path}: {detail}")]
    Unreadable {
        /// The file.
        path: String,
        /// What ffprobe or ffmpeg said.
        detail: String,
    },
}

/// An open video.
pub struct VideoReader {
    path: String,
    child: Child,
    stdout: ChildStdout,
    /// ffmpeg's error log, read on its own thread as it comes: left in its pipe, a damaged
    /// video's messages (850 KB for a 200 s clip with corrupt packets) filled the pipe and
    /// ffmpeg stopped writing frames while this reader waited for them.
    errors: Option<JoinHandle<ErrorLog>>,
    /// Frame width after rotation, pixels.
    pub width: usize,
    /// Frame height after rotation, pixels.
    pub height: usize,
    /// Frames per second.
    pub fps: f64,
    /// Frames read so far.
    pub frames_read: u64,
    /// A variable-rate video's presentation times from the first, s, in order; empty for a
    /// constant rate, and where some packets have no time ([`Self::frame_time`]).
    times: Vec<f64>,
}

fn run_tool(tool: &'static str) -> Command {
    Command::new(tool)
}

/// The distinct presentation times of the video stream's packets that are shown (not those
/// marked to be discarded, as an edit list's lead-in is), in order and from the first, s: one
/// per frame that ffmpeg gives, from the `packets` of ffprobe's JSON (read without decoding).
/// (ffmpeg drops a frame whose time rounds to the one before in its own time base, so a file
/// with times closer than that can have fewer frames than these, and its later frames take the
/// times of earlier ones.) Empty when a shown packet has no time: an AVI of MPEG-4 Part 2 with
/// B-frames gives `N/A` for a third of them, and the times left, read as a variable rate, put
/// a 2 s clip's frames up to 0.6 s late; such a video is read at its constant rate. (So is a
/// variable-rate one with packets that lack times, as MPEG transport and program streams can
/// have: its frames are then repeated or dropped to ffmpeg's constant rate.)
fn presentation_times(packets: &serde_json::Value) -> Vec<f64> {
    let shown = packets
        .as_array()
        .map(Vec::as_slice)
        .unwrap_or_default()
        .iter()
        .filter(|p| !p["flags"].as_str().unwrap_or("").contains('D'));
    let times: Option<Vec<f64>> = shown
        .map(|p| {
            p["pts_time"]
                .as_str()?
                .parse::<f64>()
                .ok()
                .filter(|t| t.is_finite())
        })
        .collect();
    let mut times = times.unwrap_or_default();
    times.sort_by(f64::total_cmp);
    times.dedup();
    if let Some(&first) = times.first() {
        times.iter_mut().for_each(|t| *t -= first);
    }
    times
}

/// Whether the frames' intervals differ by more than a timestamp's rounding: any interval
/// under half or over one and a half times the median.
fn is_variable_rate(times: &[f64]) -> bool {
    let mut gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if gaps.is_empty() {
        return false;
    }
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    gaps[0] < 0.5 * median || gaps[gaps.len() - 1] > 1.5 * median
}

/// What ffmpeg printed at `-v error`: how many lines, the first and the last.
#[derive(Debug, Default)]
struct ErrorLog {
    lines: usize,
    first: Option<String>,
    last: Option<String>,
}

impl ErrorLog {
    /// Reads `stderr` to its end on a thread of its own.
    fn collect(stderr: ChildStderr) -> JoinHandle<Self> {
        std::thread::spawn(move || {
            let mut log = Self::default();
            for line in BufReader::new(stderr).split(b'\n') {
                let Ok(line) = line else { break };
                let line = String::from_utf8_lossy(&line).trim().to_owned();
                if line.is_empty() {
                    continue;
                }
                log.lines += 1;
                if log.first.is_none() {
                    log.first = Some(line);
                } else {
                    log.last = Some(line);
                }
            }
            log
        })
    }
}

impl VideoReader {
    /// Opens a video file.
    pub fn open(path: &Path) -> Result<Self, VideoError> {
        let name = path.display().to_string();
        let bad = |detail: String| VideoError::Unreadable {
            path: name.clone(),
            detail,
        };
        let probe = run_tool("ffprobe")
            .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
            .arg(
                "stream=width,height,avg_frame_rate,r_frame_rate:stream_side_data=rotation:\
                 packet=pts_time,flags",
            )
            .args(["-of", "json"])
            .arg(path)
            .output()
            .map_err(|_| VideoError::MissingTool {
                path: name.clone(),
                tool: "ffprobe",
            })?;
        if !probe.status.success() {
            return Err(bad(String::from_utf8_lossy(&probe.stderr)
                .trim()
                .to_owned()));
        }
        let json: serde_json::Value = serde_json::from_slice(&probe.stdout)
            .map_err(|e| bad(format!("ffprobe output: {e}")))?;
        let stream = json["streams"]
            .get(0)
            .ok_or_else(|| bad("no video stream".into()))?;
        let dim = |k: &str| {
            stream[k]
                .as_u64()
                .filter(|v| *v > 0)
                .ok_or_else(|| bad(format!("no {k}")))
        };
        let (mut width, mut height) = (dim("width")? as usize, dim("height")? as usize);
        let rotation = stream["side_data_list"]
            .as_array()
            .and_then(|l| l.iter().find_map(|s| s["rotation"].as_f64()))
            .unwrap_or(0.0);
        if (rotation.abs() - 90.0).abs() < 1.0 {
            std::mem::swap(&mut width, &mut height);
        }
        let rate = |k: &str| {
            let r = stream[k].as_str().unwrap_or("0/0");
            let (n, d) = r.split_once('/').unwrap_or((r, "1"));
            let (n, d): (f64, f64) = (n.parse().unwrap_or(0.0), d.parse().unwrap_or(0.0));
            if n > 0.0 && d > 0.0 {
                Some(n / d)
            } else {
                None
            }
        };
        let fps = rate("avg_frame_rate")
            .or_else(|| rate("r_frame_rate"))
            .unwrap_or(30.0);
        // A variable-rate video gives every decoded frame once, at its own time (`vfr`; a
        // frame at the time of the one before is dropped): at ffmpeg's default constant rate
        // its frames were repeated and dropped (20 frames over 3.7 s became 39). A
        // constant-rate one keeps the default, which fills a frame that does not decode with
        // the one before, so a damaged video's later frames keep their times (with `vfr` a
        // clip that lost 40 of 1,200 frames had its later rows up to 1.3 s early). `-vsync`
        // rather than 5.1's `-fps_mode`, which older ffmpeg lacks; at `-v error` it prints no
        // deprecation note.
        let mut times = presentation_times(&json["packets"]);
        let variable = is_variable_rate(&times);
        if !variable {
            times.clear();
        }
        let mut child = run_tool("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-map", "0:v:0"])
            .args(if variable {
                &["-vsync", "vfr"][..]
            } else {
                &[]
            })
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|_| VideoError::MissingTool {
                path: name.clone(),
                tool: "ffmpeg",
            })?;
        let stdout = child.stdout.take().expect("piped stdout");
        let errors = child.stderr.take().map(ErrorLog::collect);
        Ok(Self {
            path: name,
            child,
            stdout,
            errors,
            times,
            width,
            height,
            fps,
            frames_read: 0,
        })
    }

    /// The time of frame `index` (0 for the first), s from the first frame: `index / fps` for
    /// a video of a constant rate; for a variable-rate one its presentation time as the
    /// container gives it, and past the last time known, one frame period per frame after it.
    /// (A variable-rate video's frame that does not decode is left out, so the frames after
    /// it take the times of the ones before.)
    pub fn frame_time(&self, index: u64) -> f64 {
        let known = self.times.len() as u64;
        match self.times.last() {
            Some(_) if index < known => self.times[index as usize],
            Some(last) => last + (index + 1 - known) as f64 / self.fps,
            None => index as f64 / self.fps,
        }
    }

    /// The next frame, or `None` at the end. A damaged video (truncated, corrupt: anything
    /// ffmpeg reports) gives an error after the last frame ffmpeg decoded.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, VideoError> {
        let mut rgb = vec![0u8; self.width * self.height * 3];
        let mut filled = 0;
        while filled < rgb.len() {
            match self.stdout.read(&mut rgb[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) => {
                    return Err(VideoError::Unreadable {
                        path: self.path.clone(),
                        detail: e.to_string(),
                    });
                }
            }
        }
        if filled == rgb.len() {
            self.frames_read += 1;
            return Ok(Some(Frame {
                width: self.width,
                height: self.height,
                rgb,
            }));
        }
        let status = self.child.wait().map_err(|e| VideoError::Unreadable {
            path: self.path.clone(),
            detail: e.to_string(),
        })?;
        let log = self
            .errors
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        // At `-v error` ffmpeg prints nothing for a sound file; anything it prints means the
        // file is damaged even when it exits 0 (a truncated file with its index at the start
        // gives its first frames and "partial file"; corrupt slices are concealed, decoded
        // wrong, and reported), so the frames given may be short or wrong.
        if !status.success() || filled != 0 || log.lines > 0 {
            let detail = match &log.first {
                None => format!("ffmpeg stopped after {} frames", self.frames_read),
                Some(first) if self.frames_read > 0 => format!(
                    "damaged: ffmpeg reported {} decoding errors by frame {}, the first: {first}",
                    log.lines, self.frames_read
                ),
                Some(first) => log.last.clone().unwrap_or_else(|| first.clone()),
            };
            return Err(VideoError::Unreadable {
                path: self.path.clone(),
                detail,
            });
        }
        Ok(None)
    }
}

impl Drop for VideoReader {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
