//! Output files: checked before a run does any work, and written so that a run that fails
//! leaves every file that was there before as it was.
//!
//! Each writer already writes through a temporary file and renames it; a command with several
//! outputs also stages them (each to a hidden file beside it) and renames them only once all are
//! written, so that a failure at the last one (say a loss plot into a full disk) does not leave
//! the first ones (the weights) replaced; should one of those renames fail, the ones before it
//! are put back.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::usage;

/// A hidden file beside `output` for this process (`.NAME.myoface-PID-TAG.EXT`), so that two
/// runs writing the same output do not share one, and a user's own `NAME.partial` is not
/// taken; the extension stays last, for writers that go by it (ffmpeg). A stale file of that
/// name (or a link: removing it leaves its target alone) is removed first.
pub(crate) fn temporary_beside(output: &Path, tag: &str) -> PathBuf {
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let pid = std::process::id();
    let tmp = output.with_file_name(format!(".{name}.myoface-{pid}-{tag}{ext}"));
    let _ = std::fs::remove_file(&tmp);
    tmp
}

/// Writes `bytes` to `path` with [`myoface_files::write_replacing`], naming `path` in the error.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    myoface_files::write_replacing(path, bytes)
        .with_context(|| format!("could not write {}", path.display()))
}

/// An 8-bit image (`color` RGB8 or RGBA8) encoded as PNG in memory. Encoding before writing
/// matters: the `image` crate's own file writer drops the error of its last buffered write, so
/// a small PNG on a full disk came out cut short with no error.
pub(crate) fn png_bytes(
    raw: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(raw, width, height, color)
        .context("encoding a PNG")?;
    Ok(bytes)
}

/// The folder an output goes into (`.` for a bare file name).
fn folder_of(output: &Path) -> &Path {
    output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// Fails before any work when an output cannot be written: its folder does not exist, it is
/// a folder itself, it is a read-only file (the way a user keeps a file from being replaced; a
/// rename over it would replace it all the same, even for someone who may not write it), or
/// its folder does not take a new file (tried by creating an empty one and removing it:
/// permissions, a read-only mount, `/proc`). The outputs are written at the end of
/// a run, and a failure found only then would cost the whole run (a long video's detection, a
/// training). A usage error, like any other bad argument.
pub(crate) fn check_output_folder(output: &Path) -> Result<()> {
    if output
        .as_os_str()
        .to_string_lossy()
        .ends_with(std::path::MAIN_SEPARATOR)
    {
        return Err(usage(format!(
            "{}: ends in {}; give a file name",
            output.display(),
            std::path::MAIN_SEPARATOR
        )));
    }
    let folder = folder_of(output);
    check_folder_exists(output, folder)?;
    if output.is_dir() {
        return Err(usage(format!(
            "{}: is a folder; give a file name",
            output.display()
        )));
    }
    if is_read_only(output) {
        return Err(usage(format!(
            "{}: is read-only; make it writable to have it replaced, or give another name",
            output.display()
        )));
    }
    check_writable(output, folder)
}

/// Fails when `folder`, where `output` goes, is not a folder: missing, or a file.
fn check_folder_exists(output: &Path, folder: &Path) -> Result<()> {
    if folder.is_dir() {
        Ok(())
    } else if folder.exists() {
        Err(usage(format!(
            "{}: {} is a file, not a folder",
            output.display(),
            folder.display()
        )))
    } else {
        Err(usage(format!(
            "{}: the folder {} does not exist",
            output.display(),
            folder.display()
        )))
    }
}

/// Whether `path` is a read-only file: the link itself for a link, which a rename replaces and
/// its target keeps.
pub(crate) fn is_read_only(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.permissions().readonly())
}

/// Whether `folder` takes a new file (for `output`, which names it in the error). The probe is
/// created afresh (a link of its name is removed, never followed).
fn check_writable(output: &Path, folder: &Path) -> Result<()> {
    let probe = folder.join(format!(".myoface-write-test-{}", std::process::id()));
    let _ = std::fs::remove_file(&probe);
    let created = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe);
    match created {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(usage(format!(
            "{}: cannot write into the folder {}: {e}",
            output.display(),
            folder.display()
        ))),
    }
}

/// [`check_output_folder`] for a folder of outputs (PNG frames, overlays), which is created
/// when missing; its parent must exist. Keep the returned guard for the run: a folder created
/// here that is still empty when it drops (the run failed, or wrote nothing into it) is
/// removed.
pub(crate) fn check_output_dir(dir: &Path) -> Result<OutputDir> {
    if dir.exists() && !dir.is_dir() {
        return Err(usage(format!("{}: is a file, not a folder", dir.display())));
    }
    let mut guard = OutputDir {
        created: None,
        _forced_stop: None,
    };
    if !dir.exists() {
        check_folder_exists(dir, folder_of(dir))?;
        std::fs::create_dir(dir).map_err(|e| {
            usage(format!(
                "could not create the folder {}: {e}",
                dir.display()
            ))
        })?;
        guard.created = Some(dir.to_owned());
        guard._forced_stop = Some(crate::interrupt::remove_on_forced_stop_if_empty(dir));
    }
    check_writable(dir, dir)?;
    Ok(guard)
}

/// What [`check_output_dir`] returns: the folder it created, if it did one.
pub(crate) struct OutputDir {
    created: Option<PathBuf>,
    /// A second Ctrl-C (or SIGTERM), which ends the process without running `drop`, removes it too.
    _forced_stop: Option<crate::interrupt::Temporary>,
}

impl Drop for OutputDir {
    /// Removes the created folder if it is empty (removing a folder with files in it fails).
    fn drop(&mut self) {
        if let Some(dir) = &self.created {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// [`check_output_folder`] for an output file of one format, which must also be named for it
/// (`ext`, lower case; any case is accepted): a PNG saved under `.jpg`, or binary glTF under
/// `.gltf`, would be a silent wrong answer to the tool that opens it.
pub(crate) fn check_output_file(output: &Path, ext: &str, format: &str) -> Result<()> {
    let given = output.extension().and_then(|e| e.to_str());
    // `.safetensors` alone is a hidden file's name with no extension, not a name left out.
    let name = output.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if name
        .strip_prefix('.')
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
    {
        return Err(usage(format!(
            "{}: the name is only the extension .{ext}; give one before it, such as \
             out.{ext}",
            output.display()
        )));
    }
    if !given.is_some_and(|e| e.eq_ignore_ascii_case(ext)) {
        return Err(usage(format!(
            "{}: writes {format}, so the name must end in .{ext}",
            output.display()
        )));
    }
    check_output_folder(output)
}

/// Where a path leads, for comparing two: the file itself when it exists (links followed),
/// else its folder's real path joined with its name.
pub(crate) fn resolved(p: &Path) -> PathBuf {
    if let Ok(real) = p.canonicalize() {
        return real;
    }
    let folder = folder_of(p);
    let name = p.file_name().map(PathBuf::from).unwrap_or_default();
    folder
        .canonicalize()
        .map(|f| f.join(&name))
        .unwrap_or_else(|_| p.to_owned())
}

/// Fails when two of the outputs are the same file, or an output is one of the inputs: the
/// second write would silently replace the first, or the input would be lost. Each entry is
/// (what it is, path), e.g. `("--loss-csv", path)`.
pub(crate) fn check_distinct(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    for (i, (what, out)) in outputs.iter().enumerate() {
        let r = resolved(out);
        for (other, o) in &outputs[..i] {
            if resolved(o) == r {
                return Err(usage(format!(
                    "{what} and {other} are the same file, {}: give each its own name",
                    out.display()
                )));
            }
        }
        for (input, p) in inputs {
            if resolved(p) == r {
                return Err(usage(format!(
                    "{what} {} is the {input}: writing it would destroy the input",
                    out.display()
                )));
            }
        }
    }
    Ok(())
}

/// Outputs written to hidden staging files beside their final names, and renamed into place
/// together by [`Staged::commit`]; whatever is not committed is removed when this is dropped.
/// A forced stop (the second Ctrl-C or SIGTERM) removes the staging files too.
#[derive(Default)]
pub(crate) struct Staged {
    files: Vec<(PathBuf, PathBuf)>,
    _forced_stop: Vec<crate::interrupt::Temporary>,
}

impl Staged {
    /// The file to write instead of `output` (same folder and extension, so that the rename is
    /// atomic and writers that go by the extension still do).
    pub(crate) fn stage(&mut self, output: &Path) -> PathBuf {
        let staging = temporary_beside(output, "staging");
        self._forced_stop
            .push(crate::interrupt::remove_on_forced_stop(&staging));
        self.files.push((staging.clone(), output.to_owned()));
        staging
    }

    /// Renames every staged file to its output. If one rename fails (an output made
    /// immutable), the outputs renamed before it are put back as they were (each existing one
    /// was first hard-linked to a hidden backup beside it; one that was not there is removed),
    /// the error names the one that failed, and the staging files left are removed. Where the
    /// file system makes no hard links, an output replaced before the failure stays replaced.
    pub(crate) fn commit(mut self) -> Result<()> {
        let _committing = crate::interrupt::committing();
        let files = std::mem::take(&mut self.files);
        // Per output: whether it was there, and its backup if one could be made.
        let backups: Vec<(bool, Option<PathBuf>)> = files
            .iter()
            .map(|(_, output)| {
                let existed = std::fs::symlink_metadata(output).is_ok();
                let backup = temporary_beside(output, "backup");
                let made = existed && std::fs::hard_link(output, &backup).is_ok();
                (existed, made.then_some(backup))
            })
            .collect();
        let mut result = Ok(());
        for (k, (staging, output)) in files.iter().enumerate() {
            // A file replaced keeps its permissions (a private one stays private).
            let renamed = myoface_files::keep_permissions(output, staging)
                .and_then(|()| std::fs::rename(staging, output));
            if let Err(e) = renamed {
                for ((_, done), (existed, backup)) in files[..k].iter().zip(&backups) {
                    let _ = match (existed, backup) {
                        (_, Some(b)) => std::fs::rename(b, done),
                        (false, None) => std::fs::remove_file(done),
                        (true, None) => Ok(()),
                    };
                }
                self.files = files[k..].to_vec();
                result = Err(anyhow::Error::from(e).context(format!(
                    "could not write {} (the outputs before it are as they were)",
                    output.display()
                )));
                break;
            }
        }
        for b in backups.iter().filter_map(|(_, b)| b.as_ref()) {
            let _ = std::fs::remove_file(b);
        }
        result
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (staging, _) in &self.files {
            let _ = std::fs::remove_file(staging);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("myoface-outputs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_output_named_only_by_its_extension_is_told_so() {
        let err = check_output_file(Path::new("out/.safetensors"), "safetensors", "weights")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("the name is only the extension .safetensors"),
            "{err}"
        );
        let err = check_output_file(Path::new("out/weights.bin"), "safetensors", "weights")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("so the name must end in .safetensors"),
            "{err}"
        );
    }

    #[test]
    fn the_same_file_under_two_names_is_refused() {
        let d = scratch("distinct");
        let data = d.join("pairs.csv");
        std::fs::write(&data, "x").unwrap();
        let other = d.join("sub").join("..").join("pairs.csv");
        std::fs::create_dir(d.join("sub")).unwrap();
        let err = check_distinct(&[("--loss-csv", &other)], &[("--data", &data)]).unwrap_err();
        assert!(format!("{err}").contains("is the --data"), "{err}");
        let (a, b) = (d.join("w.safetensors"), d.join("./w.safetensors"));
        let err = check_distinct(&[("-o", &a), ("--loss-csv", &b)], &[]).unwrap_err();
        assert!(format!("{err}").contains("are the same file"), "{err}");
        check_distinct(
            &[("-o", &a), ("--loss-csv", &data.with_extension("loss.csv"))],
            &[("--data", &data)],
        )
        .unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn staged_files_replace_their_outputs_only_on_commit() {
        let d = scratch("staged");
        let (a, b) = (d.join("a.csv"), d.join("b.png"));
        std::fs::write(&a, "old a").unwrap();
        {
            let mut staged = Staged::default();
            std::fs::write(staged.stage(&a), "new a").unwrap();
            let sb = staged.stage(&b);
            assert_eq!(sb.extension().unwrap(), "png");
            // Dropped without a commit, as when the second write fails.
        }
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            1,
            "staging files left behind"
        );
        // A private output stays private when it is replaced.
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&a, std::fs::Permissions::from_mode(0o600)).unwrap();
        let mut staged = Staged::default();
        std::fs::write(staged.stage(&a), "new a").unwrap();
        std::fs::write(staged.stage(&b), "new b").unwrap();
        staged.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new a");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "new b");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2);
        let mode = std::fs::metadata(&a).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_commit_puts_the_outputs_back_and_removes_its_files() {
        let d = scratch("commit");
        let (a, new, b) = (d.join("a.csv"), d.join("new.csv"), d.join("b.csv"));
        std::fs::write(&a, "old a").unwrap();
        // b is a folder with a file in it: renaming a file onto it fails.
        std::fs::create_dir(&b).unwrap();
        std::fs::write(b.join("keep"), "x").unwrap();
        let mut staged = Staged::default();
        std::fs::write(staged.stage(&a), "new a").unwrap();
        std::fs::write(staged.stage(&new), "new").unwrap();
        std::fs::write(staged.stage(&b), "new b").unwrap();
        let err = staged.commit().unwrap_err();
        assert!(format!("{err}").contains("b.csv"), "{err}");
        // The outputs written before the failure are put back: a as it was, new not there.
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["a.csv", "b.csv"], "no staging or backup file left");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn temporary_files_are_made_afresh_never_through_a_link() {
        let d = scratch("links");
        let victim = d.join("victim.txt");
        std::fs::write(&victim, "precious").unwrap();
        let out = d.join("out.csv");
        let tmp = temporary_beside(&out, "partial");
        std::os::unix::fs::symlink(&victim, &tmp).unwrap();
        write_atomically(&out, b"result").unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "result");
        assert!(!std::fs::symlink_metadata(&out).unwrap().is_symlink());
        let probe = d.join(format!(".myoface-write-test-{}", std::process::id()));
        std::os::unix::fs::symlink(&victim, &probe).unwrap();
        check_output_folder(&d.join("x.glb")).unwrap();
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
        let err = check_output_folder(&d.join("sub/")).unwrap_err();
        assert!(format!("{err}").contains("give a file name"), "{err}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_unwritable_folder_is_found_before_the_run() {
        let err = check_output_folder(Path::new("/proc/face.glb")).unwrap_err();
        assert!(
            format!("{err}").contains("cannot write into the folder /proc"),
            "{err}"
        );
        let d = scratch("isdir");
        let err = check_output_folder(&d).unwrap_err();
        assert!(format!("{err}").contains("is a folder"), "{err}");
        let file = d.join("a.glb");
        std::fs::write(&file, "x").unwrap();
        let err = check_output_folder(&file.join("x.glb")).unwrap_err();
        assert!(
            format!("{err}").ends_with("a.glb is a file, not a folder"),
            "{err}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
