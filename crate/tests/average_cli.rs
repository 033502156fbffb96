//! `realreg average`: the mean of weights files of one network, and its refusals (a file of
//! another network, a broken file, `--out` among the inputs), each naming what is wrong and
//! leaving the inputs as they were.

use std::path::{Path, PathBuf};
use std::process::Command;

use realreg::net::{BpnetConfig, NetSize, weights};

fn tiny(emb_dims: usize) -> BpnetConfig {
    BpnetConfig {
        size: NetSize::Custom,
        k: 8,
        edge_channels: [8, 8, 16, 16],
        emb_dims,
        heads: 2,
        ff_dims: 2 * emb_dims,
        ..BpnetConfig::small()
    }
}

fn write(dir: &Path, name: &str, emb_dims: usize) -> PathBuf {
    let net = tiny(emb_dims).init(&realreg::net::cpu()).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, weights::to_bytes(&net, Default::default()).unwrap()).unwrap();
    path
}

/// Every float value of the network in a weights file, in module order.
fn values(bytes: &[u8]) -> Vec<f32> {
    struct Collect(Vec<f32>);
    impl burn::module::ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<burn::Tensor<D>>) {
            self.0
                .extend(p.val().into_data().try_to_vec::<f32>().unwrap());
        }
    }
    let (net, _) = weights::from_bytes(bytes, None, &realreg::net::cpu()).unwrap();
    let mut c = Collect(Vec::new());
    burn::module::Module::visit(&net, &mut c);
    c.0
}

fn average(args: &[&Path]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_realreg"))
        .arg("average")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn average_writes_the_mean_and_refuses_what_it_cannot_average() {
    let dir = std::env::temp_dir().join(format!("realreg-average-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (write(&dir, "a.rrw", 16), write(&dir, "b.rrw", 16));
    let wide = write(&dir, "wide.rrw", 24);
    let out = dir.join("mean.rrw");
    let flag = Path::new("--out");

    // A file averaged with itself is itself, value for value; the header lists the inputs.
    let (code, err) = average(&[flag, &out, &a, &a]);
    assert_eq!(code, 0, "{err}");
    let (bytes_a, bytes_mean) = (std::fs::read(&a).unwrap(), std::fs::read(&out).unwrap());
    assert_eq!(values(&bytes_mean), values(&bytes_a));
    let (header, _) = weights::read_header(&bytes_mean).unwrap();
    assert_eq!(header.notes["averaged_from"].as_array().unwrap().len(), 2);

    // Two different files: a network of the same configuration at their midpoint.
    let (code, err) = average(&[flag, &out, &a, &b]);
    assert_eq!(code, 0, "{err}");
    let bytes_mean = std::fs::read(&out).unwrap();
    let (net, header) = weights::from_bytes(&bytes_mean, None, &realreg::net::cpu()).unwrap();
    assert_eq!(header.config, tiny(16));
    assert_eq!(header.params, burn::module::Module::num_params(&net));
    let (va, vb) = (values(&bytes_a), values(&std::fs::read(&b).unwrap()));
    let vm = values(&bytes_mean);
    assert!(va != vb);
    for ((x, y), m) in va.iter().zip(&vb).zip(&vm) {
        assert!(
            (0.5 * (x + y) - m).abs() <= 1e-6,
            "{m} is not the mean of {x} and {y}"
        );
    }

    // Refusals: exit 2, the culprit named, nothing written over.
    let before = std::fs::read(&out).unwrap();
    let (code, err) = average(&[flag, &out, &a, &wide]);
    assert_eq!(code, 2);
    assert!(
        err.contains("wide.rrw") && err.contains("cannot be averaged"),
        "{err}"
    );
    let broken = dir.join("broken.rrw");
    std::fs::write(&broken, &bytes_a[..bytes_a.len() / 2]).unwrap();
    let (code, err) = average(&[flag, &out, &a, &broken]);
    assert_eq!(code, 2);
    assert!(
        err.contains("broken.rrw") && err.contains("truncated"),
        "{err}"
    );
    assert!(
        std::fs::read(&out).unwrap() == before,
        "a refused average changed --out"
    );
    let (code, err) = average(&[flag, &a, &a, &b]);
    assert_eq!(code, 2);
    assert!(err.contains("is one of the inputs"), "{err}");
    assert!(
        std::fs::read(&a).unwrap() == bytes_a,
        "an input was overwritten"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
