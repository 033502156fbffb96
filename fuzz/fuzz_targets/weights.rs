//! Weights files (`net::weights::from_bytes`: header, checksum, burn's record, the network it
//! builds). The first byte picks how the rest is read: even, as the file; odd, "resealed" —
//! when the rest splits into the envelope (magic, length, JSON header, payload) and the header
//! is a JSON object, its `payload_len` and `crc32` are set to match the payload, so mutations
//! get past the checksum into the header's sizes and burn's record decoder.
#![no_main]
use libfuzzer_sys::fuzz_target;
use realreg::net::{cpu, weights};

fn resealed(file: &[u8]) -> Option<Vec<u8>> {
    let rest = file.strip_prefix(weights::MAGIC.as_slice())?;
    let len = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
    let json = rest.get(4..4 + len)?;
    let payload = &rest[4 + len..];
    let mut header: serde_json::Value = serde_json::from_slice(json).ok()?;
    let object = header.as_object_mut()?;
    object.insert("payload_len".into(), payload.len().into());
    object.insert("crc32".into(), crc32fast::hash(payload).into());
    let json = serde_json::to_vec(&header).ok()?;
    let mut out = weights::MAGIC.to_vec();
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(json);
    out.extend(payload);
    Some(out)
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, file)) = data.split_first() else {
        return;
    };
    let sealed;
    let bytes = if mode & 1 == 1 {
        sealed = resealed(file);
        sealed.as_deref().unwrap_or(file)
    } else {
        file
    };
    if let Ok((net, header)) = weights::from_bytes(bytes, None, &cpu()) {
        use burn::module::Module;
        assert_eq!(net.num_params(), header.params);
    }
});
