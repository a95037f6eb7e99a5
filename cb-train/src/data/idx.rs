//! IDX files (the MNIST format): big-endian magic `0x0000_08_NN` (unsigned
//! bytes, NN dimensions), NN big-endian u32 sizes, then the data. Files may be
//! gzip-compressed (detected by the gzip magic `1f 8b`).

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::TrainError;

/// Images of one split: `count` images of `rows x cols` u8 pixels, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Images {
    /// Number of images.
    pub count: usize,
    /// Image height.
    pub rows: usize,
    /// Image width.
    pub cols: usize,
    /// `count * rows * cols` pixels.
    pub pixels: Vec<u8>,
}

impl Images {
    /// Pixels of image `i`.
    pub fn image(&self, i: usize) -> &[u8] {
        let n = self.rows * self.cols;
        &self.pixels[i * n..(i + 1) * n]
    }
}

/// A labelled split.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// The images.
    pub images: Images,
    /// One label per image.
    pub labels: Vec<u8>,
}

/// Train and test splits of a data set.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// 60,000 images for MNIST and Fashion-MNIST.
    pub train: Split,
    /// 10,000 images.
    pub test: Split,
}

fn read_file(path: &Path) -> Result<Vec<u8>, TrainError> {
    let raw = std::fs::read(path).map_err(|e| TrainError::io(path, e))?;
    if raw.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(&raw[..])
            .read_to_end(&mut out)
            .map_err(|e| TrainError::Data {
                path: path.into(),
                reason: format!("gzip: {e}"),
            })?;
        Ok(out)
    } else {
        Ok(raw)
    }
}

fn bad(path: &Path, reason: impl Into<String>) -> TrainError {
    TrainError::Data {
        path: path.into(),
        reason: reason.into(),
    }
}

/// Parse an IDX byte string of unsigned bytes with `dims` dimensions; returns
/// the sizes and the data.
pub fn parse(path: &Path, bytes: &[u8], dims: u8) -> Result<(Vec<usize>, Vec<u8>), TrainError> {
    let header = bytes
        .get(..4)
        .ok_or_else(|| bad(path, "shorter than the 4-byte IDX magic"))?;
    if header[0] != 0 || header[1] != 0 {
        return Err(bad(path, format!("not an IDX file (magic {header:02x?})")));
    }
    if header[2] != 0x08 {
        return Err(bad(
            path,
            format!("IDX element type {:#04x}, expected 0x08 (u8)", header[2]),
        ));
    }
    if header[3] != dims {
        return Err(bad(
            path,
            format!("{} dimensions, expected {dims}", header[3]),
        ));
    }
    let mut sizes = Vec::new();
    for d in 0..usize::from(dims) {
        let b = bytes
            .get(4 + 4 * d..8 + 4 * d)
            .ok_or_else(|| bad(path, "header cut short"))?;
        sizes.push(u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize);
    }
    let start = 4 + 4 * usize::from(dims);
    let n = sizes
        .iter()
        .try_fold(1usize, |a, &s| a.checked_mul(s))
        .ok_or_else(|| bad(path, "sizes overflow"))?;
    let data = &bytes[start..];
    if data.len() != n {
        return Err(bad(
            path,
            format!("holds {} data bytes, its header promises {n}", data.len()),
        ));
    }
    Ok((sizes, data.to_vec()))
}

/// Load one split from an image file and a label file.
pub fn load_split(images: &Path, labels: &Path) -> Result<Split, TrainError> {
    let (isz, pixels) = parse(images, &read_file(images)?, 3)?;
    let (lsz, labels_v) = parse(labels, &read_file(labels)?, 1)?;
    if isz[0] != lsz[0] {
        return Err(bad(
            labels,
            format!(
                "{} labels for {} images in {}",
                lsz[0],
                isz[0],
                images.display()
            ),
        ));
    }
    Ok(Split {
        images: Images {
            count: isz[0],
            rows: isz[1],
            cols: isz[2],
            pixels,
        },
        labels: labels_v,
    })
}

fn find(dir: &Path, stem: &str) -> Result<PathBuf, TrainError> {
    for name in [format!("{stem}.gz"), stem.to_string()] {
        let p = dir.join(&name);
        if p.exists() {
            return Ok(p);
        }
    }
    Err(TrainError::Data {
        path: dir.join(stem),
        reason: "missing (looked for the .gz and the raw file)".into(),
    })
}

impl Dataset {
    /// Check that both splits hold images of `height x width` (the model's
    /// input), naming the split and its size otherwise; `dir` is the folder
    /// the data came from.
    pub fn require_image_size(
        &self,
        height: usize,
        width: usize,
        dir: &Path,
    ) -> Result<(), TrainError> {
        for (name, split) in [("training", &self.train), ("test", &self.test)] {
            let i = &split.images;
            if (i.rows, i.cols) != (height, width) {
                return Err(bad(
                    dir,
                    format!(
                        "the {name} images are {}x{}, the model takes {height}x{width}",
                        i.rows, i.cols
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Classes of MNIST and Fashion-MNIST: every label is in `0..CLASSES`.
pub const CLASSES: u8 = 10;

/// Check that every label of `split` (read from `path`) is a class
/// `0..CLASSES`; the error names the first bad label and its index.
pub fn check_labels(split: &Split, path: &Path) -> Result<(), TrainError> {
    match split.labels.iter().position(|&l| l >= CLASSES) {
        None => Ok(()),
        Some(i) => Err(bad(
            path,
            format!(
                "label {} at index {i} is not a class 0-{}",
                split.labels[i],
                CLASSES - 1
            ),
        )),
    }
}

/// Load a data set in the standard four-file layout from `dir`, with every
/// label checked to be one of the 10 classes.
pub fn load_dir(dir: &Path) -> Result<Dataset, TrainError> {
    let mut splits = Vec::new();
    for stem in ["train", "t10k"] {
        let images = find(dir, &format!("{stem}-images-idx3-ubyte"))?;
        let labels = find(dir, &format!("{stem}-labels-idx1-ubyte"))?;
        let split = load_split(&images, &labels)?;
        check_labels(&split, &labels)?;
        splits.push(split);
    }
    let test = splits.pop().ok_or(TrainError::Internal("two splits"))?;
    let train = splits.pop().ok_or(TrainError::Internal("two splits"))?;
    Ok(Dataset { train, test })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn idx(dims: &[u32], data: &[u8]) -> Vec<u8> {
        let mut v = vec![0, 0, 8, dims.len() as u8];
        for d in dims {
            v.extend_from_slice(&d.to_be_bytes());
        }
        v.extend_from_slice(data);
        v
    }

    #[test]
    fn parses_a_hand_made_file() {
        let (s, d) = parse(Path::new("x"), &idx(&[2, 1, 2], &[1, 2, 3, 4]), 3).unwrap();
        assert_eq!(s, vec![2, 1, 2]);
        assert_eq!(d, vec![1, 2, 3, 4]);
    }

    #[test]
    fn wrong_magic_short_file_and_wrong_dims_are_errors() {
        let p = Path::new("x");
        assert!(parse(p, &[0, 0], 1).is_err());
        assert!(parse(p, &[1, 0, 8, 1, 0, 0, 0, 0], 1).is_err());
        assert!(parse(p, &[0, 0, 9, 1, 0, 0, 0, 0], 1).is_err());
        assert!(parse(p, &idx(&[3], &[1, 2, 3]), 3).is_err());
        let short = idx(&[5], &[1, 2, 3]);
        let e = parse(p, &short, 1).unwrap_err().to_string();
        assert!(e.contains("promises 5"), "{e}");
    }

    #[test]
    fn label_count_mismatch_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let (i, l) = (dir.path().join("i"), dir.path().join("l"));
        std::fs::write(&i, idx(&[2, 1, 1], &[0, 1])).unwrap();
        std::fs::write(&l, idx(&[3], &[0, 1, 2])).unwrap();
        let e = load_split(&i, &l).unwrap_err().to_string();
        assert!(e.contains("3 labels for 2 images"), "{e}");
    }

    #[test]
    fn labels_outside_the_ten_classes_are_errors_with_their_index() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for (stem, labels) in [("train", [0u8, 9, 3]), ("t10k", [1, 200, 2])] {
            std::fs::write(
                d.join(format!("{stem}-images-idx3-ubyte")),
                idx(&[3, 1, 1], &[0, 1, 2]),
            )
            .unwrap();
            std::fs::write(
                d.join(format!("{stem}-labels-idx1-ubyte")),
                idx(&[3], &labels),
            )
            .unwrap();
        }
        let e = load_dir(d).unwrap_err().to_string();
        assert!(
            e.contains("label 200 at index 1") && e.contains("t10k-labels"),
            "{e}"
        );
    }

    #[test]
    fn missing_directory_is_a_clear_error() {
        let e = load_dir(Path::new("/nonexistent/mnist"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("train-images-idx3-ubyte") && e.contains("missing"),
            "{e}"
        );
    }
}
