//! Videos made by ffmpeg: one whose packets are corrupt all through, one whose frame rate
//! varies, and an AVI whose packets lack times; and a lossless JPEG that ffmpeg writes. Needs
//! ffmpeg, which `scripts/setup.sh` installs.

use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use myoface_au::frame::Frame;
use myoface_au::video::VideoReader;

fn ffmpeg(args: &[&str]) {
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-nostdin"])
        .args(args)
        .status()
        .expect("ffmpeg (installed by scripts/setup.sh)");
    assert!(status.success(), "ffmpeg {args:?}");
}

/// The times of every frame of `video`, s from the first.
fn frame_times(video: &std::path::Path) -> Vec<f64> {
    let mut reader = VideoReader::open(video).unwrap();
    let mut times = Vec::new();
    while reader.next_frame().unwrap().is_some() {
        times.push(reader.frame_time(reader.frames_read - 1));
    }
    times
}

/// ffmpeg reports an error for nearly every frame, far more than a pipe holds, and the reader
/// still reaches the end and says the video is damaged. (It used to hang: ffmpeg's error log
/// was read only after the last frame, and ffmpeg stopped sending frames once the log's pipe
/// was full.)
#[test]
fn a_video_with_corrupt_packets_throughout_is_read_to_its_end() {
    let dir = std::env::temp_dir().join(format!("myoface-damaged-video-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let clean = dir.join("clean.mp4");
    let noisy = dir.join("noisy.mp4");
    // 40 s of intra-only frames at 160 x 120: about 150 KB of error messages once corrupted.
    let (clean_arg, noisy_arg) = (clean.to_str().unwrap(), noisy.to_str().unwrap());
    let source = "testsrc=s=160x120:r=30:d=40";
    ffmpeg(&[
        "-f", "lavfi", "-i", source, "-c:v", "libx264", "-g", "1", clean_arg,
    ]);
    let noise = "noise=amount=200";
    ffmpeg(&["-i", clean_arg, "-c", "copy", "-bsf:v", noise, noisy_arg]);
    let (send, receive) = mpsc::channel();
    let path = noisy.clone();
    std::thread::spawn(move || {
        let (mut frames, mut last) = (0u64, f64::NAN);
        let end = VideoReader::open(&path).and_then(|mut r| {
            while r.next_frame()?.is_some() {
                frames += 1;
                last = r.frame_time(frames - 1);
            }
            Ok(())
        });
        let _ = send.send((frames, last, end));
    });
    let (frames, last, end) = receive
        .recv_timeout(Duration::from_secs(120))
        .expect("the reader reaches the end of the video within 120 s instead of hanging");
    let e = end
        .expect_err("a video corrupt all through is an error")
        .to_string();
    println!("{frames} frames, the last at {last} s, then: {e}");
    assert!(e.contains("noisy.mp4") && e.contains("damaged"), "{e}");
    assert!(frames > 0, "the frames ffmpeg decoded come first");
    // Frames that do not decode are filled, so the last keeps its time in the 40 s clip.
    assert!(
        (last - (40.0 - 1.0 / 30.0)).abs() < 0.05,
        "{frames} frames, the last at {last}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A variable-rate video gives each of its frames once, at its own time: ten frames 0.1 s
/// apart, then ten 0.3 s apart. (They came out at a constant 10 per second before: 39 frames,
/// repeated ones among them, timed by their index.)
#[test]
fn a_variable_rate_video_gives_each_frame_once_at_its_time() {
    let dir = std::env::temp_dir().join(format!("myoface-vfr-video-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let video = dir.join("vfr.mkv");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=s=64x48:r=10:d=2",
        "-vf",
        "setpts='if(lt(N,10),N,N*3-20)/10/TB'",
        "-vsync",
        "vfr",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        video.to_str().unwrap(),
    ]);
    let times = frame_times(&video);
    // The encoder moves some of the later times by up to 0.1 s (the file holds 1.8 s where
    // 1.9 was asked): the checks are the first ten's, the gaps after and the last.
    assert_eq!(times.len(), 20, "{times:?}");
    for (n, t) in times.iter().take(10).enumerate() {
        assert!((t - n as f64 / 10.0).abs() < 1e-3, "{times:?}");
    }
    assert!(
        times.windows(2).skip(10).all(|w| w[1] - w[0] >= 0.19),
        "{times:?}"
    );
    assert!((times[19] - 3.7).abs() < 1e-3, "{times:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// An AVI of MPEG-4 Part 2 with B-frames, whose packets ffprobe gives partly without a time
/// (`N/A`), is read at its constant rate: frame i at i / 30 s. (The times that were there had
/// been read as a variable rate, and the 60 frames of a 2 s clip ran to 2.6 s.)
#[test]
fn an_avi_whose_packets_lack_times_is_read_at_its_constant_rate() {
    let dir = std::env::temp_dir().join(format!("myoface-avi-video-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let video = dir.join("bframes.avi");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=s=64x48:r=30:d=2",
        "-c:v",
        "mpeg4",
        "-bf",
        "2",
        video.to_str().unwrap(),
    ]);
    let times = frame_times(&video);
    assert_eq!(times.len(), 60, "{times:?}");
    for (n, t) in times.iter().enumerate() {
        assert!((t - n as f64 / 30.0).abs() < 1e-6, "{times:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A lossless JPEG (ffmpeg's `ljpeg`), whose colours the decoder scrambles without an error, is
/// refused with a message that says what to do; it had given a face-less frame of colour noise.
#[test]
fn a_lossless_jpeg_is_refused_saying_so() {
    let dir = std::env::temp_dir().join(format!("myoface-ljpeg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let photo = dir.join("lossless.jpg");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=s=64x48:d=1",
        "-frames:v",
        "1",
        "-c:v",
        "ljpeg",
        "-strict",
        "-1",
        photo.to_str().unwrap(),
    ]);
    let e = Frame::open(&photo).unwrap_err().to_string();
    assert!(
        e.contains("lossless.jpg") && e.contains("lossless JPEG is not read"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
