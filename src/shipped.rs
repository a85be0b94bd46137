//! The shipped scenarios, robots and thruster table, embedded in the binary, so that an
//! installed `rauv` (`cargo install --path .`) runs `rauv sim ellipse` without the source
//! tree. They are looked up in this order: a `scenarios/` folder beside the working
//! directory (the repository, or a user's own copy), the folder named by the environment
//! variable `RAUV_SCENARIOS`, then the embedded copies, written once into a cache folder
//! (`$XDG_CACHE_HOME/rauv` or `~/.cache/rauv`, else the system's temporary folder) so that
//! the relative paths inside them resolve as in the repository.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The embedded files, by path relative to `scenarios/`.
const FILES: [(&str, &str); 9] = [
    ("ellipse.toml", include_str!("../scenarios/ellipse.toml")),
    ("faults.toml", include_str!("../scenarios/faults.toml")),
    ("pool.toml", include_str!("../scenarios/pool.toml")),
    (
        "station-keep.toml",
        include_str!("../scenarios/station-keep.toml"),
    ),
    (
        "robots/karst.toml",
        include_str!("../scenarios/robots/karst.toml"),
    ),
    (
        "robots/bluerov2-heavy.toml",
        include_str!("../scenarios/robots/bluerov2-heavy.toml"),
    ),
    (
        "robots/tilt3.toml",
        include_str!("../scenarios/robots/tilt3.toml"),
    ),
    (
        "thrusters/t200-16v.csv",
        include_str!("../scenarios/thrusters/t200-16v.csv"),
    ),
    (
        "thrusters/README.md",
        include_str!("../scenarios/thrusters/README.md"),
    ),
];

/// Environment variable naming a scenarios folder to use before the embedded one.
pub const SCENARIOS_ENV: &str = "RAUV_SCENARIOS";

/// The names of the shipped scenarios (`ellipse`, ...).
pub fn scenario_names() -> Vec<&'static str> {
    FILES
        .iter()
        .filter_map(|(path, _)| path.strip_suffix(".toml").filter(|p| !p.contains('/')))
        .collect()
}

/// The scenarios folder to read `relative` from: `./scenarios`, `$RAUV_SCENARIOS` or the
/// embedded copy (see the module documentation); `None` when `relative` is in none of them.
pub fn find(relative: &str) -> Result<Option<PathBuf>> {
    let mut folders = vec![PathBuf::from("scenarios")];
    folders.extend(std::env::var_os(SCENARIOS_ENV).map(PathBuf::from));
    for folder in &folders {
        let path = folder.join(relative);
        if path.is_file() {
            return Ok(Some(path));
        }
    }
    if !FILES.iter().any(|(path, _)| *path == relative) {
        return Ok(None);
    }
    Ok(Some(embedded_folder()?.join(relative)))
}

/// The embedded files written out (once per version and contents) into the cache folder.
fn embedded_folder() -> Result<PathBuf> {
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("rauv");
    let digest = rauv_sim::metadata::sha256_hex(
        FILES
            .iter()
            .flat_map(|(p, t)| [p.as_bytes(), t.as_bytes()])
            .flatten()
            .copied()
            .collect::<Vec<u8>>()
            .as_slice(),
    );
    let folder = cache.join(format!(
        "scenarios-{}-{}",
        env!("CARGO_PKG_VERSION"),
        &digest[..12]
    ));
    if folder.is_dir() {
        return Ok(folder);
    }
    // Written beside and renamed into place, so that a folder that exists is complete.
    let staging = cache.join(format!(".scenarios-staging-{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        for (path, text) in FILES {
            let file = staging.join(path);
            std::fs::create_dir_all(file.parent().unwrap_or(&staging))?;
            std::fs::write(file, text)?;
        }
        match std::fs::rename(&staging, &folder) {
            // Another rauv wrote the same folder first: theirs is as good.
            Err(_) if folder.is_dir() => std::fs::remove_dir_all(&staging),
            other => other,
        }
    };
    write().with_context(|| format!("writing the shipped scenarios to {}", folder.display()))?;
    Ok(folder)
}
