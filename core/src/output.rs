//! Output folders: every writer of a folder (bench, merge, sweep, import, export, the report)
//! refuses one that exists and is not empty, so that nothing already written is lost.

use std::path::Path;

/// Whether `dir` exists and holds anything.
pub fn is_occupied(dir: &Path) -> std::io::Result<bool> {
    Ok(dir.exists() && std::fs::read_dir(dir)?.next().is_some())
}

/// What a refusal of the occupied `dir` says.
pub fn refusal(dir: &Path) -> String {
    format!(
        "output folder {} exists and is not empty; nothing is overwritten, choose another",
        dir.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_folder_with_something_in_it_is_occupied() {
        let d = tempfile::tempdir().unwrap();
        let missing = d.path().join("new");
        assert!(!is_occupied(&missing).unwrap());
        std::fs::create_dir(&missing).unwrap();
        assert!(!is_occupied(&missing).unwrap());
        std::fs::write(missing.join("x"), b"").unwrap();
        assert!(is_occupied(&missing).unwrap());
    }
}
