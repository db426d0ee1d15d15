//! Writers. Every file is written through a temporary file in the target
//! folder and renamed into place, so a failure never leaves a half-written
//! file.

pub mod abaqus;
pub mod gmsh;
pub mod medit;
pub mod read;
pub mod vtu;

pub use gmsh::MshVersion;

use std::io::Write;
use std::path::Path;

/// Why an output could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: the output path has no file name")]
    NoFileName { path: String },
    #[error("{path}: unknown mesh format '.{ext}' (expected .msh, .vtu, .mesh or .inp)")]
    UnknownFormat { path: String, ext: String },
}

/// Mesh file formats, chosen from the extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    Msh(MshVersion),
    Vtu,
    Medit,
    Abaqus,
}

impl MeshFormat {
    /// The format of `path` by its extension (`.msh` takes `msh`).
    pub fn of(path: &Path, msh: MshVersion) -> Result<Self, WriteError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "msh" => Ok(MeshFormat::Msh(msh)),
            "vtu" => Ok(MeshFormat::Vtu),
            "mesh" => Ok(MeshFormat::Medit),
            "inp" => Ok(MeshFormat::Abaqus),
            _ => Err(WriteError::UnknownFormat { path: path.display().to_string(), ext }),
        }
    }
}

/// Writes a hex-dominant mesh in the format its extension names,
/// atomically (see [`write_atomic`]).
pub fn write_mesh(path: &Path, mesh: &crate::hexdom::HexDomMesh, msh: MshVersion) -> Result<MeshFormat, WriteError> {
    let format = MeshFormat::of(path, msh)?;
    write_atomic(path, |w| match format {
        MeshFormat::Msh(v) => gmsh::write_msh(mesh, v, w),
        MeshFormat::Vtu => vtu::write_hexdom(mesh, true, w),
        MeshFormat::Medit => medit::write_mesh(mesh, w),
        MeshFormat::Abaqus => abaqus::write_inp(mesh, w),
    })?;
    Ok(format)
}

/// Writes `path` atomically: `write` fills a temporary sibling file, which
/// is synced and renamed over `path` only when everything succeeded.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let shown = path.display().to_string();
    let io = |source| WriteError::Io { path: shown.clone(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| WriteError::NoFileName { path: shown.clone() })?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        w.get_ref().sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}
