//! `myoface detect`: AUs and blendshapes of the faces in photos and videos, as an OpenFace-style
//! CSV.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use myoface::au_detect::aus;
use myoface::au_detect::frame::{Frame, FrameError};
use myoface::au_detect::landmarker::{Face, FaceLandmarker, LandmarkerOptions};
use myoface::au_detect::openface::{AuFrame, write_csv};
use myoface::au_detect::pose::HeadPoseSolver;
use myoface::tissue::assets::ModelBundle;
use myoface::tissue::canonical::CanonicalMesh;

use crate::usage;

#[derive(clap::Args)]
pub struct DetectArgs {
    /// Photos (JPEG, PNG, BMP, TIFF, WebP, GIF's first frame), videos (mp4, m4v, mov, avi, mkv,
    /// webm, mpg, mpeg, ts, mts, m2ts, 3gp, wmv, flv, ogv; decoded by ffmpeg) and folders of
    /// photos. A file or folder that does not exist is bad usage, before any work.
    #[arg(required = true, value_name = "PATH")]
    inputs: Vec<PathBuf>,
    /// The CSV to write: one row per face (a row with `success` 0 for a photo or frame without
    /// one). In a video a person keeps their `face_id` from frame to frame; `confidence` is the
    /// landmark network's presence score.
    #[arg(short, long, default_value = "aus.csv")]
    output: PathBuf,
    /// Most faces per photo, strongest first.
    #[arg(long, allow_negative_numbers = true, default_value_t = 4, value_parser = at_least_one::<usize>)]
    max_faces: usize,
    /// Also write each photo (and video frame) with its landmarks drawn into this folder (PNG).
    #[arg(long, value_name = "DIR")]
    overlay: Option<PathBuf>,
    /// Read at most this many frames of each video.
    #[arg(long, allow_negative_numbers = true, value_parser = at_least_one::<u64>)]
    max_frames: Option<u64>,
}

/// A count given on the command line: a whole number of at least 1 (the parser's own message
/// for `-1` was "invalid digit found in string").
fn at_least_one<T>(text: &str) -> Result<T, String>
where
    T: std::str::FromStr<Err = std::num::ParseIntError> + PartialOrd + From<u8>,
{
    match text.parse::<T>() {
        Ok(v) if v >= T::from(1) => Ok(v),
        Err(e) if *e.kind() == std::num::IntErrorKind::PosOverflow => {
            Err("too large a number for a count".into())
        }
        _ => Err("expected a whole number of at least 1".into()),
    }
}

const IMAGE_EXTENSIONS: [&str; 8] = ["jpg", "jpeg", "png", "bmp", "tif", "tiff", "webp", "gif"];
/// The extensions read as videos: containers that ffmpeg reads, and that no photo has.
const VIDEO_EXTENSIONS: [&str; 15] = [
    "mp4", "m4v", "mov", "avi", "mkv", "webm", "mpg", "mpeg", "ts", "mts", "m2ts", "3gp", "wmv",
    "flv", "ogv",
];

fn extension(p: &Path) -> String {
    p.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Whether `p` is read as a video (by its extension).
fn is_video(p: &Path) -> bool {
    VIDEO_EXTENSIONS.contains(&extension(p).as_str())
}

/// The files to read: files as given, folders' images sorted by name (a folder's videos are
/// named in a note and not read).
fn expand(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let listed: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("could not list {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.is_file())
                .collect();
            // A folder's videos are not read (a folder of clips would read for hours), but
            // they are not passed over in silence either.
            let videos = listed.iter().filter(|f| is_video(f)).count();
            if videos > 0 {
                tell!(
                    "myoface: note: {} holds {videos} video{}, which a folder does not read; \
                     give {} as files to read {}",
                    p.display(),
                    if videos == 1 { "" } else { "s" },
                    if videos == 1 { "it" } else { "them" },
                    if videos == 1 { "it" } else { "them" },
                );
            }
            let mut found: Vec<PathBuf> = listed
                .into_iter()
                .filter(|f| IMAGE_EXTENSIONS.contains(&extension(f).as_str()))
                .collect();
            found.sort();
            files.extend(found);
        } else if p.is_file() {
            files.push(p.clone());
        } else if p.exists() {
            // A device or a pipe: /dev/zero would be read until memory runs out.
            return Err(usage(format!(
                "{}: not a regular file (give photos, videos or folders)",
                p.display()
            )));
        } else {
            return Err(usage(format!("{}: no such file or folder", p.display())));
        }
    }
    Ok(files)
}

pub fn run(args: DetectArgs) -> Result<()> {
    let files = expand(&args.inputs)?;
    if files.is_empty() {
        // Only folders can come up empty: every file given is read.
        let folders: Vec<String> = args
            .inputs
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        return Err(usage(format!(
            "no images among the inputs: the folder{} {} hold{} no {} files",
            if folders.len() == 1 { "" } else { "s" },
            folders.join(", "),
            if folders.len() == 1 { "s" } else { "" },
            IMAGE_EXTENSIONS.join(", ")
        )));
    }
    crate::check_output_file(&args.output, "csv", "an OpenFace-style CSV")?;
    let inputs: Vec<(&str, &Path)> = files.iter().map(|f| ("input", f.as_path())).collect();
    crate::outputs::check_distinct(&[("-o", &args.output)], &inputs)?;
    // The overlay folder, if this run creates it, goes again should nothing be written into it.
    let _overlay_dir = match &args.overlay {
        Some(dir) => {
            crate::outputs::check_distinct(&[("-o", &args.output), ("--overlay", dir)], &[])?;
            check_overlay_names(dir, &files)?;
            let created = crate::outputs::check_output_dir(dir)?;
            check_overlays_writable(dir, &files)?;
            Some(created)
        }
        None => None,
    };
    let bundle = ModelBundle::open_default()?;
    let member = |n: &str| bundle.member(&format!("{n}.tflite"));
    let landmarker = FaceLandmarker::new(
        &member("face_detector")?,
        &member("face_landmarks_detector")?,
        &member("face_blendshapes")?,
        LandmarkerOptions {
            max_faces: args.max_faces,
            ..Default::default()
        },
    )
    .with_context(|| {
        format!(
            "the networks in {} could not be read",
            bundle.origin().display()
        )
    })?;
    let mesh = CanonicalMesh::from_bundle(&bundle)?;
    let canonical_cm: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.map(|v| v / 10.0)).collect();
    let solver = HeadPoseSolver::new(&canonical_cm, &mesh.procrustes_weights)
        .context("the canonical face of the bundle does not have 468 vertices")?;
    let bar = ProgressBar::new(files.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} {msg} [{elapsed} < {eta}]")
            .expect("valid template"),
    );
    let mut rows = Vec::new();
    let mut failed = Vec::new();
    for file in &files {
        bar.set_message(
            file.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        );
        if is_video(file) {
            let video = detect_video(
                &landmarker,
                &solver,
                file,
                args.overlay.as_deref(),
                args.max_frames,
                &mut rows,
            );
            match video {
                Err(e) if e.is::<OverlayWriteError>() => return Err(e),
                Err(e) => failed.push(format!("{e:#}")),
                Ok(()) => {}
            }
            bar.inc(1);
            continue;
        }
        match detect_one(&landmarker, &solver, file, args.overlay.as_deref()) {
            Ok(mut r) => rows.append(&mut r),
            // An output that cannot be written ends the run, as the CSV's would.
            Err(e) if e.is::<OverlayWriteError>() => return Err(e),
            Err(e) => failed.push(format!("{e:#}")),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    // Nothing read at all (a damaged video's first frames count): an older CSV stays.
    if failed.len() == files.len() && rows.is_empty() {
        for f in &failed {
            tell!("error: {f}");
        }
        bail!(
            "none of the {} inputs could be read; {} was not written",
            files.len(),
            args.output.display()
        );
    }
    write_csv(&args.output, &rows)?;
    let faces = rows.iter().filter(|r| r.success).count();
    // A damaged video's rows before the damage are written, but it was not read without one.
    tell!(
        "myoface: {} of {} inputs read without an error, {faces} faces, written to {}",
        files.len() - failed.len(),
        files.len(),
        args.output.display()
    );
    // The inputs' errors before the output's name, which may fail to print (`> /dev/full`).
    for f in &failed {
        tell!("error: {f}");
    }
    crate::say(args.output.display())?;
    if !failed.is_empty() {
        bail!(
            "{} of {} inputs could not be read, or not in full; the rows that were read are in {}",
            failed.len(),
            files.len(),
            args.output.display()
        );
    }
    Ok(())
}

/// The rows of the faces of one frame (a `success` 0 row when there is none), each face with
/// its `face_id`: its place in a photo, its track number in a video. The confidence is the
/// landmark network's presence score, which a face tracked from the frame before has as well as
/// a detected one (OpenFace's confidence is likewise its landmark model's).
fn frame_rows(
    faces: &[(u32, Face)],
    solver: &HeadPoseSolver,
    frame: &Frame,
    input: &str,
    index: u64,
    timestamp: f64,
) -> Vec<AuFrame> {
    let (w, h) = (frame.width as f32, frame.height as f32);
    if faces.is_empty() {
        return vec![AuFrame::no_face(input, index, timestamp)];
    }
    faces
        .iter()
        .map(|(id, f)| {
            let intensity = aus::intensities(f, w, h);
            AuFrame {
                input: input.to_owned(),
                frame: index,
                face_id: *id,
                timestamp,
                confidence: f.presence,
                success: true,
                intensity,
                present: aus::presence(&intensity),
                blendshapes: Some(f.blendshapes),
                pose: solver.solve(&f.landmarks, w, h).map(|p| p.openface()),
            }
        })
        .collect()
}

/// Every frame of a video (frames numbered from 1, timestamps from
/// [`myoface::au_detect::video::VideoReader::frame_time`]). Rows of the frames read before a
/// decoding error are kept.
fn detect_video(
    landmarker: &FaceLandmarker,
    solver: &HeadPoseSolver,
    file: &Path,
    overlay: Option<&Path>,
    max_frames: Option<u64>,
    rows: &mut Vec<AuFrame>,
) -> Result<()> {
    let mut reader = myoface::au_detect::video::VideoReader::open(file)?;
    let mut tracker = myoface::au_detect::landmarker::FaceTracker::default();
    let input = file.display().to_string();
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    while max_frames.is_none_or(|m| reader.frames_read < m) {
        let Some(frame) = reader.next_frame()? else {
            break;
        };
        let index = reader.frames_read;
        let faces = tracker
            .next_tracked(landmarker, &frame)
            .with_context(|| format!("{}: frame {index}: face networks", file.display()))?;
        rows.extend(frame_rows(
            &faces,
            solver,
            &frame,
            &input,
            index,
            reader.frame_time(index - 1),
        ));
        if let Some(dir) = overlay {
            // Named with an extension, which `overlay_path` takes off: `my.clip_00001` alone
            // would lose `.clip_00001` as if it were one.
            draw_overlay(
                &frame,
                &faces,
                Path::new(&format!("{stem}_{index:05}.png")),
                dir,
            )?;
        }
    }
    Ok(())
}

fn detect_one(
    landmarker: &FaceLandmarker,
    solver: &HeadPoseSolver,
    file: &Path,
    overlay: Option<&Path>,
) -> Result<Vec<AuFrame>> {
    let frame = Frame::open(file).map_err(|e| match e {
        // A file named for neither, which could be read but not decoded: the decoder's own
        // words ("The file extension `."heic"` was not recognized") do not say what is read.
        FrameError::Decode { path, detail }
            if !IMAGE_EXTENSIONS.contains(&extension(file).as_str())
                && std::fs::File::open(file).is_ok() =>
        {
            anyhow::anyhow!(
                "{path}: not a photo this reads ({detail}), and not named as a video ({})",
                VIDEO_EXTENSIONS.join(", ")
            )
        }
        e => e.into(),
    })?;
    let faces: Vec<(u32, Face)> = (0..)
        .zip(
            landmarker
                .detect(&frame)
                .with_context(|| format!("{}: face networks", file.display()))?,
        )
        .collect();
    let rows = frame_rows(&faces, solver, &frame, &file.display().to_string(), 1, 0.0);
    if let Some(dir) = overlay {
        draw_overlay(&frame, &faces, file, dir)?;
    }
    Ok(rows)
}

/// The photo with each face's landmarks as small green dots, as `DIR/<name>.png`.
fn draw_overlay(frame: &Frame, faces: &[(u32, Face)], file: &Path, dir: &Path) -> Result<()> {
    let mut img =
        image::RgbImage::from_raw(frame.width as u32, frame.height as u32, frame.rgb.clone())
            .context("image buffer")?;
    let r = ((frame.width.max(frame.height) as f32) / 400.0)
        .ceil()
        .max(1.0) as i64;
    for (_, f) in faces {
        for p in &f.landmarks {
            let (cx, cy) = (
                (p[0] * frame.width as f32) as i64,
                (p[1] * frame.height as f32) as i64,
            );
            for dy in -r..=r {
                for dx in -r..=r {
                    let (x, y) = (cx + dx, cy + dy);
                    if x >= 0
                        && y >= 0
                        && (x as u32) < img.width()
                        && (y as u32) < img.height()
                        && dx * dx + dy * dy <= r * r
                    {
                        img.put_pixel(x as u32, y as u32, image::Rgb([40, 230, 60]));
                    }
                }
            }
        }
    }
    let out = overlay_path(dir, file);
    let (w, h) = img.dimensions();
    crate::outputs::png_bytes(img.as_raw(), w, h, image::ExtendedColorType::Rgb8)
        .and_then(|bytes| crate::outputs::write_atomically(&out, &bytes))
        .map_err(|e| {
            OverlayWriteError {
                path: out,
                detail: format!("{:#}", e.root_cause()),
            }
            .into()
        })
}

/// Where the overlay of `file` goes: `DIR/<its name without the extension>.png`.
fn overlay_path(dir: &Path, file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into());
    dir.join(format!("{stem}.png"))
}

/// The video stem of a frame overlay's name `STEM_NNNNN` (five digits or more: frame 100000 on
/// has six), or `None` for another name.
fn video_of_frame(name: &str) -> Option<&str> {
    name.rsplit_once('_')
        .filter(|(_, n)| n.len() >= 5 && n.bytes().all(|b| b.is_ascii_digit()))
        .map(|(stem, _)| stem)
}

/// Fails before any work when two photos would write the same overlay (`a.jpg` and `a.png`),
/// or an overlay would replace one of the photos (the overlay folder is the photos' folder).
fn check_overlay_names(dir: &Path, files: &[PathBuf]) -> Result<()> {
    let stem = |f: &Path| f.file_stem().map(|s| s.to_string_lossy().into_owned());
    // A video writes STEM_00001.png, STEM_00002.png, ...: two videos of one stem, or a photo
    // named like one of those frames, would overwrite each other.
    let mut videos: std::collections::HashMap<String, &Path> = std::collections::HashMap::new();
    for file in files.iter().filter(|f| is_video(f)) {
        let s = stem(file).unwrap_or_default();
        if let Some(first) = videos.insert(s.clone(), file) {
            return Err(usage(format!(
                "--overlay: the videos {} and {} would both write {}/{s}_NNNNN.png; put them in \
                 separate runs or rename one",
                first.display(),
                file.display(),
                dir.display()
            )));
        }
    }
    for file in files.iter().filter(|f| !is_video(f)) {
        let s = stem(file).unwrap_or_default();
        let frame_of = video_of_frame(&s).and_then(|v| videos.get(v));
        if let Some(video) = frame_of {
            return Err(usage(format!(
                "--overlay: {} would write {}/{s}.png, the name of a frame of {}; put them in \
                 separate runs or rename one",
                file.display(),
                dir.display(),
                video.display()
            )));
        }
    }
    let inputs: std::collections::HashSet<PathBuf> =
        files.iter().map(|f| crate::outputs::resolved(f)).collect();
    let mut seen: std::collections::HashMap<PathBuf, &Path> = std::collections::HashMap::new();
    for file in files.iter().filter(|f| !is_video(f)) {
        let out = overlay_path(dir, file);
        if let Some(first) = seen.insert(out.clone(), file) {
            return Err(usage(format!(
                "--overlay: {} and {} would both write {}; put them in separate runs or \
                 rename one",
                first.display(),
                file.display(),
                out.display()
            )));
        }
        if inputs.contains(&crate::outputs::resolved(&out)) {
            return Err(usage(format!(
                "the overlay {} is the input: writing it would destroy the input",
                out.display()
            )));
        }
    }
    Ok(())
}

/// Fails before any work when an overlay would replace a read-only file: a photo's
/// `DIR/NAME.png`, or any `DIR/STEM_NNNNN.png` of a video's frames (how many it has is known
/// only once it is read).
fn check_overlays_writable(dir: &Path, files: &[PathBuf]) -> Result<()> {
    let refuse = |out: &Path| {
        Err(usage(format!(
            "--overlay: {} is read-only and this run would replace it; make it writable, or \
             give another folder",
            out.display()
        )))
    };
    for file in files {
        if !is_video(file) {
            let out = overlay_path(dir, file);
            if crate::outputs::is_read_only(&out) {
                return refuse(&out);
            }
        }
    }
    let stems: std::collections::HashSet<String> = files
        .iter()
        .filter(|f| is_video(f))
        .filter_map(|f| f.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    if stems.is_empty() {
        return Ok(());
    }
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("could not list {}", dir.display()))?;
    for entry in entries.filter_map(|e| e.ok()) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let of_a_video = name
            .strip_suffix(".png")
            .and_then(video_of_frame)
            .is_some_and(|stem| stems.contains(stem));
        if of_a_video && crate::outputs::is_read_only(&entry.path()) {
            return refuse(&entry.path());
        }
    }
    Ok(())
}

/// An overlay image could not be written: an output failure, which ends the run (unlike an
/// input that cannot be read, which is reported and skipped).
#[derive(Debug)]
struct OverlayWriteError {
    path: PathBuf,
    detail: String,
}

impl std::fmt::Display for OverlayWriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "could not write the overlay {}: {}",
            self.path.display(),
            self.detail
        )
    }
}

impl std::error::Error for OverlayWriteError {}

#[cfg(test)]
mod tests {
    use super::*;

    /// A video's frame overlays keep the whole stem, dots included (`my.clip.mp4` wrote every
    /// frame to `my.png`), and are told from other names past frame 99999.
    #[test]
    fn frame_overlays_are_named_by_the_whole_stem() {
        let out = overlay_path(Path::new("o"), Path::new("my.clip_00001.png"));
        assert_eq!(out, Path::new("o/my.clip_00001.png"));
        assert_eq!(video_of_frame("my.clip_00001"), Some("my.clip"));
        assert_eq!(video_of_frame("clip_123456"), Some("clip"));
        assert_eq!(video_of_frame("clip_0001"), None);
        assert_eq!(video_of_frame("clip_0000x"), None);
    }
}
