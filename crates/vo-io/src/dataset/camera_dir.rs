//! A folder of images whose natural sort order is capture order.

use super::natural_sort::natural_cmp;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// PNG or JPEG by extension, not hidden (writers often use `.name.tmp` before renaming).
pub fn is_image_name(name: &str) -> bool {
    if name.starts_with('.') {
        return false;
    }
    let lower = name.to_ascii_lowercase();
    lower.ends_with(".png") || lower.ends_with(".jpg") || lower.ends_with(".jpeg")
}

/// How many images [`list_images`] would return, without building the list (the daemon's
/// status counts a camera directory of any size every second).
pub fn count_images(dir: &Path) -> Result<usize> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut n = 0;
    for entry in rd {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        if entry.file_name().to_str().is_some_and(is_image_name) && entry.file_type().is_ok_and(|t| t.is_file()) {
            n += 1;
        }
    }
    Ok(n)
}

/// The images of `dir` in natural order (plain files only; links are left to the caller).
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut names = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let Some(name) = entry.file_name().to_str().map(str::to_owned) else {
            continue;
        };
        if is_image_name(&name) && entry.file_type().map(|t| t.is_file()).unwrap_or(false) {
            names.push(name);
        }
    }
    names.sort_by(|a, b| natural_cmp(a, b));
    Ok(names.into_iter().map(|n| dir.join(n)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_images_in_natural_order() {
        let d = tempfile::tempdir().unwrap();
        for n in ["10.png", "9.PNG", "x.txt", ".11.png", "2.jpeg"] {
            std::fs::write(d.path().join(n), b"").unwrap();
        }
        assert_eq!(count_images(d.path()).unwrap(), 3);
        std::fs::create_dir(d.path().join("1.png")).unwrap();
        let names: Vec<String> = list_images(d.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["2.jpeg", "9.PNG", "10.png"]);
        assert!(
            list_images(&d.path().join("missing"))
                .unwrap_err()
                .to_string()
                .contains("missing")
        );
    }
}
