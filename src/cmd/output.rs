//! What a command may write, checked before it writes anything: never over a file that exists
//! unless `--force`, and never over one of its own inputs (not even with `--force`). Every
//! `--out` goes through here: a file (`calibrate --out`) or the files a command writes into a
//! directory (`sim`, `demo`, `replay plot | export | tracking`). And whether a run's outputs,
//! estimated, fit in the free space ([`room_for`]), as `circum preflight` asks of the log
//! directory.

use std::path::{Path, PathBuf};

use anyhow::bail;

/// The input `path` is, if it is one of `inputs` (the same file however either is spelt: one
/// device and inode).
fn same_as<'a>(path: &Path, inputs: &'a [PathBuf]) -> Option<&'a Path> {
    use std::os::unix::fs::MetadataExt as _;
    let out = std::fs::metadata(path).ok()?;
    inputs.iter().map(PathBuf::as_path).find(|input| {
        std::fs::metadata(input).is_ok_and(|m| m.dev() == out.dev() && m.ino() == out.ino())
    })
}

/// `path` may be written by `flag`: it is none of `inputs`, and it does not exist or `force`
/// says to replace it.
pub fn fresh_file(flag: &str, path: &Path, inputs: &[PathBuf], force: bool) -> anyhow::Result<()> {
    let shown = path.display();
    if let Some(input) = same_as(path, inputs) {
        bail!(
            "{flag} {shown} is the input {}: writing it would destroy it; give another path",
            input.display()
        );
    }
    if path.is_dir() {
        bail!("{flag} {shown} is a directory; give a file's path");
    }
    if !force && std::fs::symlink_metadata(path).is_ok() {
        bail!("{flag} {shown} exists; give another path, or --force to replace it");
    }
    Ok(())
}

/// The files `names` a command writes into `dir` (its `flag`): none is one of `inputs`, and
/// none exists unless `force`. Every name that exists is listed.
pub fn fresh_files_in(
    flag: &str,
    dir: &Path,
    names: &[String],
    inputs: &[PathBuf],
    force: bool,
) -> anyhow::Result<()> {
    let mut existing = Vec::new();
    for name in names {
        let path = dir.join(name);
        if let Some(input) = same_as(&path, inputs) {
            bail!(
                "{flag} {}: {name} there is the input {}: writing it would destroy it; give another directory",
                dir.display(),
                input.display()
            );
        }
        if std::fs::symlink_metadata(&path).is_ok() {
            existing.push(name.as_str());
        }
    }
    if !force && !existing.is_empty() {
        bail!(
            "{flag} {} already holds {}; give another directory, or --force to replace them",
            dir.display(),
            existing.join(", ")
        );
    }
    Ok(())
}

/// Creates `path` for writing: exclusively unless `force` (a file made since the check is not
/// overwritten either).
pub fn create(path: &Path, force: bool) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true);
    if force {
        options.create(true).truncate(true);
    } else {
        options.create_new(true);
    }
    options.open(path)
}

/// Bytes an unprivileged user may still write on the file system that holds `dir` (its nearest
/// existing ancestor when `dir` is not made yet), as `circum preflight` counts them.
pub fn free_bytes(dir: &Path) -> anyhow::Result<u64> {
    use anyhow::Context as _;
    let mut at = dir;
    while !at.exists() {
        match at.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => at = parent,
            _ => {
                at = Path::new(".");
                break;
            }
        }
    }
    let s = nix::sys::statvfs::statvfs(at)
        .with_context(|| format!("the free space of {}", at.display()))?;
    // f_bavail counts the blocks an unprivileged user may take, in units of f_frsize.
    Ok(s.blocks_available() as u64 * s.fragment_size() as u64)
}

/// `need` bytes as a person reads them: `1.7 GB`, `250.0 MB`, `12.3 kB`, `512 B`.
pub fn bytes_text(need: f64) -> String {
    let units = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")];
    for (size, unit) in units {
        if need >= size {
            return format!("{:.1} {unit}", need / size);
        }
    }
    format!("{need:.0} B")
}

/// Refuses a run whose outputs, estimated at `need` bytes (`how`: the estimate's terms), do not
/// fit in the free space of `dir`: both numbers in the message. Checked before anything is
/// written, so a run never fills the disk half way.
pub fn room_for(flag: &str, dir: &Path, need: f64, how: &str) -> anyhow::Result<()> {
    let free = free_bytes(dir)?;
    if need > free as f64 {
        bail!(
            "{flag} {}: the run would write about {} ({how}) and {} is free there; shorten it or free some space",
            dir.display(),
            bytes_text(need),
            bytes_text(free as f64)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_is_never_an_output_and_an_existing_file_needs_force() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("cal.mcap");
        std::fs::write(&input, "log").unwrap();
        let other = dir.path().join("map.toml");
        let inputs = vec![input.clone()];
        let spelt = dir.path().join(".").join("cal.mcap");
        for force in [false, true] {
            let err = fresh_file("--out", &spelt, &inputs, force).unwrap_err();
            assert!(err.to_string().contains("is the input"), "{err}");
        }
        assert!(fresh_file("--out", &other, &inputs, false).is_ok());
        std::fs::write(&other, "old").unwrap();
        let err = fresh_file("--out", &other, &inputs, false).unwrap_err();
        assert!(err.to_string().contains("--force to replace it"), "{err}");
        assert!(fresh_file("--out", &other, &inputs, true).is_ok());
        let names = vec!["map.toml".to_string(), "new.png".to_string()];
        let err = fresh_files_in("--out", dir.path(), &names, &inputs, false).unwrap_err();
        assert!(err.to_string().contains("already holds map.toml;"), "{err}");
        assert!(fresh_files_in("--out", dir.path(), &names, &inputs, true).is_ok());
        assert!(create(&other, false).is_err());
        assert!(create(&other, true).is_ok());
    }

    #[test]
    fn the_space_check_says_both_numbers() {
        let dir = tempfile::tempdir().unwrap();
        let free = free_bytes(&dir.path().join("not/made/yet")).unwrap();
        assert!(free > 0);
        let err = room_for("--out", dir.path(), 1e18, "a test").unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("would write about 1000000.0 TB (a test) and ")
                && text.contains(" is free there"),
            "{text}"
        );
        assert!(room_for("--out", dir.path(), 1.0, "a byte").is_ok());
        assert_eq!(bytes_text(1.7e9), "1.7 GB");
        assert_eq!(bytes_text(512.0), "512 B");
    }
}
