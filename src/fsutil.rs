//! Files are written atomically: to a temporary file beside the target, then renamed, so
//! an interrupted write never leaves a truncated file behind. Every file of ours that holds
//! tensors is a burnpack with a `format` metadata entry, checked on reading.

use std::path::Path;

use anyhow::{Context, Result, bail};
use burn::store::burn_pack::{Bytes, Reader};

/// Parses a burnpack file's bytes and checks that its `format` entry is `format`.
pub fn read_burnpack(raw: Vec<u8>, format: &str) -> Result<Reader> {
    let reader = Reader::from_bytes(Bytes::from_bytes_vec(raw)).context("not a burnpack file, or a damaged one")?;
    let found = reader.metadata().get("format").context("no `format` entry")?;
    if found != format {
        bail!("format `{found}` is not `{format}`");
    }
    Ok(reader)
}

pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", Path::new(&tmp).display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot rename into {}", path.display()))
}
