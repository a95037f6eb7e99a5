//! `cb-train data fetch`: download the official MNIST or Fashion-MNIST IDX
//! files and check each against its published SHA-256 before keeping it.
//!
//! The machine this project is developed on has no general internet access,
//! so this path is exercised only by unit tests of the checking logic; the
//! download itself is untested here.

use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::TrainError;

/// A downloadable data set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// MNIST (LeCun, Cortes, Burges), from the PyTorch mirror of the original
    /// files.
    Mnist,
    /// Fashion-MNIST (Xiao, Rasul, Vollgraf 2017), from Zalando's bucket.
    FashionMnist,
}

impl std::str::FromStr for Source {
    type Err = TrainError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "mnist" => Ok(Self::Mnist),
            "fashion-mnist" | "fashion" => Ok(Self::FashionMnist),
            other => Err(TrainError::UnknownName {
                kind: "data set",
                name: other.to_string(),
                expected: "mnist, fashion-mnist".into(),
            }),
        }
    }
}

/// `(file name, SHA-256)` of the four files.
pub type Manifest = [(&'static str, &'static str); 4];

impl Source {
    /// Base URL the four files are fetched from.
    pub fn base_url(self) -> &'static str {
        match self {
            Self::Mnist => "https://ossci-datasets.s3.amazonaws.com/mnist/",
            Self::FashionMnist => "http://fashion-mnist.s3-website.eu-central-1.amazonaws.com/",
        }
    }

    /// The files and their published SHA-256 digests.
    pub fn manifest(self) -> Manifest {
        match self {
            Self::Mnist => [
                (
                    "train-images-idx3-ubyte.gz",
                    "440fcabf73cc546fa21475e81ea370265605f56be210a4024d2ca8f203523609",
                ),
                (
                    "train-labels-idx1-ubyte.gz",
                    "3552534a0a558bbed6aed32b30c495cca23d567ec52cac8be1a0730e8010255c",
                ),
                (
                    "t10k-images-idx3-ubyte.gz",
                    "8d422c7b0a1c1c79245a5bcf07fe86e33eeafee792b84584aec276f5a2dbc4e6",
                ),
                (
                    "t10k-labels-idx1-ubyte.gz",
                    "f7ae60f92e00ec6debd23a6088c31dbd2371eca3ffa0defaefb259924204aec6",
                ),
            ],
            Self::FashionMnist => [
                (
                    "train-images-idx3-ubyte.gz",
                    "3aede38d61863908ad78613f6a32ed271626dd12800ba2636569512369268a84",
                ),
                (
                    "train-labels-idx1-ubyte.gz",
                    "a04f17134ac03560a47e3764e11b92fc97de4d1bfaf8ba1a3aa29af54cc90845",
                ),
                (
                    "t10k-images-idx3-ubyte.gz",
                    "346e55b948d973a97e58d2351dde16a484bd415d4595297633bb08f03db6a073",
                ),
                (
                    "t10k-labels-idx1-ubyte.gz",
                    "67da17c76eaffca5446c3361aaab5c3cd6d1c2608764d35dfb1850b086bf8dd5",
                ),
            ],
        }
    }
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Check `bytes` (the content of `name`) against `expected`.
pub fn verify(name: &Path, bytes: &[u8], expected: &str) -> Result<(), TrainError> {
    let got = sha256_hex(bytes);
    if got != expected {
        return Err(TrainError::Data {
            path: name.into(),
            reason: format!("SHA-256 {got}, expected {expected}; the file was not kept"),
        });
    }
    Ok(())
}

fn download(url: &str) -> Result<Vec<u8>, TrainError> {
    let bad = |reason: String| TrainError::Data {
        path: PathBuf::from(url),
        reason,
    };
    let response = ureq::get(url).call().map_err(|e| bad(e.to_string()))?;
    let mut bytes = Vec::new();
    response
        .into_body()
        .into_reader()
        .read_to_end(&mut bytes)
        .map_err(|e| bad(e.to_string()))?;
    Ok(bytes)
}

/// Download the four files of `source` into `dir`. A file already present with
/// the right digest is kept; one with a wrong digest is downloaded again. Each
/// download is checked before it is renamed into place.
pub fn fetch(source: Source, dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
    std::fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
    let mut out = Vec::new();
    for (name, digest) in source.manifest() {
        let path = dir.join(name);
        if let Ok(existing) = std::fs::read(&path)
            && verify(&path, &existing, digest).is_ok()
        {
            out.push(path);
            continue;
        }
        let bytes = download(&format!("{}{name}", source.base_url()))?;
        verify(&path, &bytes, digest)?;
        let tmp = path.with_extension("gz.part");
        std::fs::write(&tmp, &bytes).map_err(|e| TrainError::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| TrainError::io(&path, e))?;
        out.push(path);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_matches_the_standard_test_vector() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn a_wrong_digest_is_an_error_naming_both() {
        let e = verify(Path::new("x.gz"), b"abc", &"0".repeat(64)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("ba7816bf") && msg.contains("000000"), "{msg}");
        assert!(verify(Path::new("x.gz"), b"abc", &sha256_hex(b"abc")).is_ok());
    }

    #[test]
    fn manifests_are_well_formed() {
        for s in [Source::Mnist, Source::FashionMnist] {
            for (name, digest) in s.manifest() {
                assert!(name.ends_with("-ubyte.gz"));
                assert_eq!(digest.len(), 64);
                assert!(digest.bytes().all(|b| b.is_ascii_hexdigit()));
            }
        }
        assert!("kmnist".parse::<Source>().is_err());
    }
}
