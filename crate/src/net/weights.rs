//! Weight files: a header that names the preset, the sizes and a checksum, then burn's
//! record (burnpack) of the parameters.
//!
//! Layout: `b"RRWEIGHT"`, a little-endian `u32` header length, the header as JSON
//! ([`WeightsHeader`]), then the payload. Loading checks the magic, the format version, the
//! payload length and CRC-32, that the header's configuration is valid (k ≤
//! [`super::config::MAX_K`], input sizes ≤ [`super::config::MAX_INPUT_POINTS`]) and needs no
//! more parameters than the payload holds ([`BpnetConfig::min_parameters`], checked before the
//! network is built), that the built network has the header's parameter count and, when the
//! caller expects a preset or sizes, that they match — each a distinct [`WeightsError`].

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};

use super::bpnet::Bpnet;
use super::config::BpnetConfig;

pub const MAGIC: &[u8; 8] = b"RRWEIGHT";
pub const FORMAT_VERSION: u32 = 1;

/// What a weights file says about itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsHeader {
    pub format: u32,
    /// `"bpnet"` for every network of [`BpnetConfig`] (BPNet, DCP, PRNet and IDAM are its
    /// switches; `config.prnet` and `config.idam` tell PRNet and IDAM apart).
    pub model: String,
    /// The preset name of `config.size`.
    pub preset: String,
    pub config: BpnetConfig,
    pub params: usize,
    pub payload_len: usize,
    /// CRC-32 (IEEE) of the payload.
    pub crc32: u32,
    /// Free-form provenance (training iterations, data, date).
    #[serde(default)]
    pub notes: serde_json::Map<String, serde_json::Value>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WeightsError {
    #[error("not a realreg weights file (missing the RRWEIGHT magic)")]
    BadMagic,
    #[error("weights file is truncated: {0}")]
    Truncated(String),
    #[error("weights header is not valid: {0}")]
    Header(String),
    #[error("weights format {found} is not supported (this build reads {FORMAT_VERSION})")]
    Version { found: u32 },
    #[error("weights are corrupted: checksum {actual:08x}, header says {expected:08x}")]
    Checksum { expected: u32, actual: u32 },
    #[error("weights are for {found}, expected {expected}")]
    Mismatch { expected: String, found: String },
    #[error("weights do not fit the network: {0}")]
    Record(String),
    #[error("could not read or write weights file {path}: {message}")]
    Io { path: String, message: String },
}

/// The bytes of a weights file for `net`.
pub fn to_bytes(
    net: &Bpnet,
    notes: serde_json::Map<String, serde_json::Value>,
) -> Result<Vec<u8>, WeightsError> {
    let params = net.num_params();
    let payload = net
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| WeightsError::Record(e.to_string()))?;
    let payload: &[u8] = &payload;
    let config = net.config().clone();
    let header = WeightsHeader {
        format: FORMAT_VERSION,
        model: "bpnet".into(),
        preset: config.size.name().into(),
        config,
        params,
        payload_len: payload.len(),
        crc32: crc32fast::hash(payload),
        notes,
    };
    let json = serde_json::to_vec(&header).map_err(|e| WeightsError::Header(e.to_string()))?;
    let mut out = Vec::with_capacity(12 + json.len() + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(payload);
    Ok(out)
}

/// [`to_bytes`] for a network on a device whose readbacks must be awaited (burn-wgpu in a
/// browser, where a synchronous read traps): every parameter and running statistic is read
/// with `into_data_async`, in module order, into a copy of the network whose tensors live on
/// the CPU device, which is then written. The bytes equal `to_bytes` of the same network.
pub async fn to_bytes_async(
    net: &Bpnet,
    notes: serde_json::Map<String, serde_json::Value>,
) -> Result<Vec<u8>, WeightsError> {
    use burn::module::{ModuleMapper, ModuleVisitor, Param, ParamId};
    use burn::tensor::{Tensor, TensorData};

    /// Every float tensor of the module, flattened, with its shape and parameter id.
    struct Collect(Vec<(Tensor<1>, Vec<usize>, ParamId)>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let t = param.val();
            let dims = t.dims().to_vec();
            self.0.push((t.flatten::<1>(0, D - 1), dims, param.id));
        }
    }
    /// Replaces the float tensors, in the same order (checked by id), with the host data.
    struct Fill {
        data: std::vec::IntoIter<(TensorData, ParamId)>,
        device: Device,
        error: Option<String>,
    }
    impl ModuleMapper for Fill {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (own_id, tensor, _) = param.consume();
            match self.data.next() {
                Some((d, id))
                    if id == own_id && d.shape().as_slice() == tensor.dims().as_slice() =>
                {
                    Param::initialized(id, Tensor::from_data(d, &self.device))
                }
                _ => {
                    self.error
                        .get_or_insert_with(|| "parameter order or shapes differ".into());
                    Param::initialized(own_id, tensor)
                }
            }
        }
    }

    let mut collect = Collect(Vec::new());
    net.visit(&mut collect);
    let mut data = Vec::with_capacity(collect.0.len());
    for (tensor, dims, id) in collect.0 {
        let values = super::read_f32(tensor)
            .await
            .map_err(|e| WeightsError::Record(format!("parameter readback: {e}")))?;
        data.push((TensorData::new(values, dims), id));
    }
    let cpu = super::cpu();
    let mut fill = Fill {
        data: data.into_iter(),
        device: cpu.clone(),
        error: None,
    };
    // A clone keeps every id (running statistics included); the mapper swaps its tensors for
    // host ones.
    let host = net.clone().map(&mut fill);
    if let Some(e) = fill
        .error
        .or(fill.data.next().map(|_| "parameters left over".into()))
    {
        return Err(WeightsError::Record(format!(
            "copying to the CPU device: {e}"
        )));
    }
    to_bytes(&host, notes)
}

/// Splits and checks a weights file: its header and payload.
pub fn read_header(bytes: &[u8]) -> Result<(WeightsHeader, &[u8]), WeightsError> {
    if bytes.len() < 12 || &bytes[..8] != MAGIC {
        // A file that stops within the first 12 bytes but starts as a weights file does is
        // truncated, not foreign.
        return Err(
            if bytes.len() < 12 && MAGIC.starts_with(&bytes[..bytes.len().min(8)]) {
                WeightsError::Truncated(format!("{} bytes", bytes.len()))
            } else {
                WeightsError::BadMagic
            },
        );
    }
    let len = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes")) as usize;
    let json = bytes.get(12..12 + len).ok_or_else(|| {
        WeightsError::Truncated(format!("header of {len} bytes, file of {}", bytes.len()))
    })?;
    let header: WeightsHeader =
        serde_json::from_slice(json).map_err(|e| WeightsError::Header(e.to_string()))?;
    if header.format != FORMAT_VERSION {
        return Err(WeightsError::Version {
            found: header.format,
        });
    }
    let payload = &bytes[12 + len..];
    if payload.len() < header.payload_len {
        return Err(WeightsError::Truncated(format!(
            "payload of {} bytes, header says {}",
            payload.len(),
            header.payload_len
        )));
    }
    if payload.len() > header.payload_len {
        return Err(WeightsError::Header(format!(
            "the payload has {} bytes but the header says {}: {} extra bytes at the end of the file",
            payload.len(),
            header.payload_len,
            payload.len() - header.payload_len
        )));
    }
    let actual = crc32fast::hash(payload);
    if actual != header.crc32 {
        return Err(WeightsError::Checksum {
            expected: header.crc32,
            actual,
        });
    }
    header
        .config
        .validate()
        .map_err(|e| WeightsError::Header(e.to_string()))?;
    Ok((header, payload))
}

/// Builds the network a weights file describes. `expected`, when given, must have the same
/// sizes (the ablation switches may differ: they change no parameter).
pub fn from_bytes(
    bytes: &[u8],
    expected: Option<&BpnetConfig>,
    device: &Device,
) -> Result<(Bpnet, WeightsHeader), WeightsError> {
    let (header, payload) = read_header(bytes)?;
    if header.model != "bpnet" {
        return Err(WeightsError::Mismatch {
            expected: "bpnet".into(),
            found: header.model.clone(),
        });
    }
    if let Some(want) = expected {
        let sizes = |c: &BpnetConfig| (c.k, c.edge_channels, c.emb_dims, c.heads, c.ff_dims);
        if sizes(want) != sizes(&header.config) {
            let describe = |c: &BpnetConfig| {
                format!(
                    "{} (k {}, edge {:?}, d {}, heads {}, ff {})",
                    c.size.name(),
                    c.k,
                    c.edge_channels,
                    c.emb_dims,
                    c.heads,
                    c.ff_dims
                )
            };
            return Err(WeightsError::Mismatch {
                expected: describe(want),
                found: describe(&header.config),
            });
        }
    }
    let config = expected.cloned().unwrap_or_else(|| header.config.clone());
    let needed = config.min_parameters();
    if needed.saturating_mul(4) > payload.len() as u128 {
        return Err(WeightsError::Header(format!(
            "the sizes in the header need at least {needed} parameters ({} bytes), the payload \
             has {} bytes",
            needed.saturating_mul(4),
            payload.len()
        )));
    }
    let net = config
        .init(device)
        .map_err(|e| WeightsError::Header(e.to_string()))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(payload.to_vec()))
        .map_err(|e| WeightsError::Record(e.to_string()))?;
    let net = net
        .try_load_record(record)
        .map_err(|e| WeightsError::Record(e.to_string()))?;
    if net.num_params() != header.params {
        return Err(WeightsError::Header(format!(
            "header says {} parameters, the network has {}",
            header.params,
            net.num_params()
        )));
    }
    Ok((net, header))
}

/// The shipped weights: `$REALREG_WEIGHTS`, else `crate/weights/bpnet-small.rrw` of this
/// source tree.
#[cfg(not(target_arch = "wasm32"))]
pub fn default_path() -> std::path::PathBuf {
    match std::env::var_os("REALREG_WEIGHTS") {
        Some(p) => p.into(),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/bpnet-small.rrw"),
    }
}

/// The bundled DCP(v2)-style baseline: `crate/weights/dcp-small.rrw` of this source tree
/// (softmax matcher, trained with the pose MSE loss at 45°; `crate/weights/MODEL_CARD.md`).
#[cfg(not(target_arch = "wasm32"))]
pub fn default_dcp_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/dcp-small.rrw")
}

/// The bundled PRNet baseline: `crate/weights/prnet-small.rrw` of this source tree
/// ([`super::prnet`]; `crate/weights/MODEL_CARD.md`).
#[cfg(not(target_arch = "wasm32"))]
pub fn default_prnet_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/prnet-small.rrw")
}

/// The bundled IDAM(GNN) baseline: `crate/weights/idam-small.rrw` ([`super::idam`]).
#[cfg(not(target_arch = "wasm32"))]
pub fn default_idam_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/idam-small.rrw")
}

/// The bundled IDAM-M (IDAM with the paper's guidelines): `crate/weights/idam-m-small.rrw`.
pub fn default_idam_m_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/idam-m-small.rrw")
}

/// [`from_bytes`] on a file.
pub fn load(
    path: &std::path::Path,
    expected: Option<&BpnetConfig>,
    device: &Device,
) -> Result<(Bpnet, WeightsHeader), WeightsError> {
    let bytes = std::fs::read(path).map_err(|e| WeightsError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    from_bytes(&bytes, expected, device)
}

/// Writes atomically (a temporary file renamed into place), so an interrupted save never
/// leaves a corrupt file behind.
#[cfg(not(target_arch = "wasm32"))]
pub fn save(path: &std::path::Path, bytes: &[u8]) -> Result<(), WeightsError> {
    let io = |e: std::io::Error| WeightsError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    crate::io::write_atomic(path, bytes).map_err(io)
}
