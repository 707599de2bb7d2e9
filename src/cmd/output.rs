//! What a command may write, checked before it writes anything: never over a file that exists
//! unless `--force`, and never over one of its own inputs (not even with `--force`). Every
//! `--out` goes through here: a file (`calibrate --out`) or the files a command writes into a
//! directory (`sim`, `demo`, `replay plot | export | tracking`).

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
}
