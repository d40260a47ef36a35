//! The pieces every checkpoint and policy file is built from: named entries of one burnpack
//! file (burn-store's format). A component writes its own entries under a prefix (which tells
//! several of them in one file apart) and restores itself from them: [`super::td3::Td3`],
//! [`super::replay::ReplayBuffer`]; the trainers add their JSON state and write the file.

use anyhow::{Context, Result, bail};
use burn::optim::ModuleOptimizer;
use burn::store::burn_pack::{Bytes, DType, Tensor as PackTensor};
use burn::store::{BurnpackStore, ModuleSnapshot};

pub use burn::store::burn_pack::Reader;

/// An f32 tensor entry.
pub fn float_entry(name: &str, v: &[f32], shape: Vec<usize>) -> PackTensor {
    let raw: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PackTensor::new(name.into(), DType::F32, shape, None, Bytes::from_bytes_vec(raw))
}

/// The f32 values of entry `name`, which must hold `len` of them.
pub fn floats(reader: &Reader, name: &str, len: usize) -> Result<Vec<f32>> {
    let raw = entry(reader, name)?;
    if raw.len() != 4 * len {
        bail!("entry `{name}` holds {} bytes, expected {}", raw.len(), 4 * len);
    }
    Ok(raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect())
}

/// A u8 entry holding `b`.
pub fn bytes_entry(name: &str, b: Bytes) -> PackTensor {
    PackTensor::new(name.into(), DType::U8, vec![b.len()], None, b)
}

/// The bytes of entry `name`, or an error naming it.
pub fn entry(reader: &Reader, name: &str) -> Result<Vec<u8>> {
    reader.tensor_data(name).with_context(|| format!("cannot read entry `{name}`"))
}

/// A u8 entry holding `module`'s burn-store pack (parameter ids included); `what` names it in
/// the error.
pub fn module_entry<M: ModuleSnapshot + Clone>(name: &str, module: &M, what: &str) -> Result<PackTensor> {
    let mut store = BurnpackStore::from_bytes(None);
    module.clone().save_into(&mut store).with_context(|| format!("cannot pack {what}"))?;
    Ok(bytes_entry(name, store.get_bytes().with_context(|| format!("cannot pack {what}"))?))
}

/// Loads entry `name` (a [`module_entry`]) into `module`, which must have its shapes; `what`
/// names it in the error.
pub fn load_module<M: ModuleSnapshot>(reader: &Reader, name: &str, module: &mut M, what: &str) -> Result<()> {
    let mut store = BurnpackStore::from_bytes(Some(Bytes::from_bytes_vec(entry(reader, name)?)));
    module.load_from(&mut store).with_context(|| format!("entry `{name}` does not fit {what}"))?;
    Ok(())
}

/// A u8 entry holding an Adam state (moments and step count per parameter id); `what` names
/// it in the error.
pub fn optim_entry(name: &str, optim: &ModuleOptimizer, what: &str) -> Result<PackTensor> {
    Ok(bytes_entry(name, optim.into_bytes().with_context(|| format!("cannot pack {what}"))?))
}

/// The Adam state of entry `name` (an [`optim_entry`]), in place of `optim`'s.
pub fn load_optim(reader: &Reader, name: &str, optim: &mut ModuleOptimizer) -> Result<()> {
    *optim = optim.clone().from_bytes(Bytes::from_bytes_vec(entry(reader, name)?)).with_context(|| format!("invalid entry `{name}`"))?;
    Ok(())
}
