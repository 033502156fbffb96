//! A registrar's state: the device (burn's CPU device, or WebGPU in a browser) and the loaded
//! network. Shared (`Rc`) with the jobs it starts, so an asynchronous stage keeps what it
//! needs alive across its awaits.

use std::cell::RefCell;
use std::rc::Rc;

use burn::tensor::Device;

use super::error::{Code, WebError, WebResult, weights_error};
use crate::net::{Bpnet, WeightsHeader, weights};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Cpu,
    #[cfg_attr(not(feature = "webgpu"), allow(dead_code))]
    Webgpu,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Webgpu => "webgpu",
        }
    }
}

pub struct Engine {
    pub backend: Backend,
    pub device: Device,
    /// The network, its header and its weights file (fine-tuning reloads the file onto the
    /// autodiff device).
    net: RefCell<Option<Loaded>>,
}

struct Loaded {
    net: Rc<Bpnet>,
    header: WeightsHeader,
    bytes: Rc<Vec<u8>>,
}

impl Engine {
    pub fn cpu() -> Rc<Engine> {
        Rc::new(Engine {
            backend: Backend::Cpu,
            device: crate::net::cpu(),
            net: RefCell::new(None),
        })
    }

    #[cfg(feature = "webgpu")]
    pub async fn webgpu() -> WebResult<Rc<Engine>> {
        let device = webgpu_device().await?;
        Ok(Rc::new(Engine {
            backend: Backend::Webgpu,
            device,
            net: RefCell::new(None),
        }))
    }

    /// Loads a weights file onto this engine's device, replacing the current network.
    pub fn load_weights(&self, bytes: &[u8]) -> WebResult<WeightsHeader> {
        let (net, header) =
            weights::from_bytes(bytes, None, &self.device).map_err(weights_error)?;
        self.net.replace(Some(Loaded {
            net: Rc::new(net),
            header: header.clone(),
            bytes: Rc::new(bytes.to_vec()),
        }));
        Ok(header)
    }

    /// Installs a network (e.g. a fine-tuned one) with its header and weights file.
    pub fn set_net(&self, net: Bpnet, header: WeightsHeader, bytes: Vec<u8>) {
        self.net.replace(Some(Loaded {
            net: Rc::new(net),
            header,
            bytes: Rc::new(bytes),
        }));
    }

    pub fn unload(&self) {
        self.net.replace(None);
    }

    pub fn net(&self) -> Option<Rc<Bpnet>> {
        self.net.borrow().as_ref().map(|l| l.net.clone())
    }

    pub fn header(&self) -> Option<WeightsHeader> {
        self.net.borrow().as_ref().map(|l| l.header.clone())
    }

    /// The loaded weights file.
    pub fn weights_bytes(&self) -> Option<Rc<Vec<u8>>> {
        self.net.borrow().as_ref().map(|l| l.bytes.clone())
    }

    pub fn require_net(&self) -> WebResult<Rc<Bpnet>> {
        self.net().ok_or_else(|| {
            WebError::new(
                Code::MethodUnavailable,
                "method bpnet needs network weights: create the registrar with weights \
                 (the bundled ones load by default) or call loadWeights",
            )
        })
    }
}

#[cfg(feature = "webgpu")]
thread_local! {
    /// burn initialises one wgpu runtime per selector; later registrars share its device.
    static WEBGPU: RefCell<Option<Device>> = const { RefCell::new(None) };
}

/// The browser's WebGPU device through burn-wgpu, initialised asynchronously once.
#[cfg(feature = "webgpu")]
async fn webgpu_device() -> WebResult<Device> {
    if let Some(d) = WEBGPU.with(|w| w.borrow().clone()) {
        return Ok(d);
    }
    let gpu = js_sys::Reflect::get(&js_sys::global(), &"navigator".into())
        .ok()
        .filter(|n| !n.is_undefined())
        .and_then(|n| js_sys::Reflect::get(&n, &"gpu".into()).ok())
        .filter(|g| !g.is_undefined() && !g.is_null());
    if gpu.is_none() {
        return Err(WebError::new(
            Code::BackendUnavailable,
            "WebGPU is not available here (navigator.gpu is missing: an older browser, a \
             non-secure context, or node)",
        ));
    }
    let device = Device::wgpu_options()
        .graphics_api(burn::tensor::wgpu::WgpuBackend::WebGpu)
        .init_async()
        .await
        .map_err(|e| {
            WebError::new(
                Code::BackendUnavailable,
                format!("WebGPU initialisation failed: {e}"),
            )
        })?;
    WEBGPU.with(|w| w.replace(Some(device.clone())));
    Ok(device)
}
