//! A video whose packets are corrupt all through: ffmpeg reports an error for nearly every
//! frame, far more than a pipe holds, and the reader still reaches the end and says the video is
//! damaged. (It used to hang: ffmpeg's error log was read only after the last frame, and
//! ffmpeg stopped sending frames once the log's pipe was full.) Needs ffmpeg, which
//! `scripts/setup.sh` installs.

use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use myoface_au::video::VideoReader;

fn ffmpeg(args: &[&str]) {
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-nostdin"])
        .args(args)
        .status()
        .expect("ffmpeg (installed by scripts/setup.sh)");
    assert!(status.success(), "ffmpeg {args:?}");
}

#[test]
fn a_video_with_corrupt_packets_throughout_is_read_to_its_end() {
    let dir = std::env::temp_dir().join(format!("myoface-damaged-video-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let clean = dir.join("clean.mp4");
    let noisy = dir.join("noisy.mp4");
    // 40 s of intra-only frames at 160 x 120: about 150 KB of error messages once corrupted.
    ffmpeg(
        &[
            "-f",
            "lavfi",
            "-i",
            "testsrc=s=160x120:r=30:d=40",
            "-c:v",
            "libx264",
            "-g",
            "1",
        ]
        .into_iter()
        .chain([clean.to_str().unwrap()])
        .collect::<Vec<_>>(),
    );
    ffmpeg(
        &[
            "-i",
            clean.to_str().unwrap(),
            "-c",
            "copy",
            "-bsf:v",
            "noise=amount=200",
        ]
        .into_iter()
        .chain([noisy.to_str().unwrap()])
        .collect::<Vec<_>>(),
    );
    let (send, receive) = mpsc::channel();
    let path = noisy.clone();
    std::thread::spawn(move || {
        let mut frames = 0u64;
        let end = VideoReader::open(&path).and_then(|mut r| {
            while r.next_frame()?.is_some() {
                frames += 1;
            }
            Ok(())
        });
        let _ = send.send((frames, end));
    });
    let (frames, end) = receive
        .recv_timeout(Duration::from_secs(120))
        .expect("the reader reaches the end of the video within 120 s instead of hanging");
    let e = end
        .expect_err("a video corrupt all through is an error")
        .to_string();
    println!("{frames} frames, then: {e}");
    assert!(e.contains("noisy.mp4") && e.contains("damaged"), "{e}");
    assert!(frames > 0, "the frames ffmpeg decoded come first");
    std::fs::remove_dir_all(&dir).ok();
}
